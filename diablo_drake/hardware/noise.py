"""Seeded white noise that a plain Drake ``Simulator`` reproduces with no extra call.

Drake's ``RandomSource`` keeps its generator in the context and takes its seed from
``SetRandomContext``; a simulator that skips that call runs with Drake's default seed, not
the configuration's. Here sample ``k`` (held over ``[k dt, (k + 1) dt)``) is a pure
function of ``(seed, stream, k)``: numpy's ``default_rng([seed, stream, block])`` fills
blocks of samples, computed once and cached. The seed is a numeric parameter, so
``DiabloSimulation.reset(seed=...)`` changes it without a rebuild.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex

_BLOCK = 1000  # samples per block (1 s at 1 kHz)
_EPS = 1e-9  # a sample time read back as k dt - 1e-16 still belongs to sample k


class NoiseStream:
    """The samples of one seeded stream: ``sample(seed, k)`` is a pure function of
    ``(seed, stream, k)`` (blocks of ``_BLOCK`` samples, computed once and cached), and
    ``index(t)`` the sample held at time ``t``. Shared by :class:`WhiteNoiseSource` and the
    sensor models that draw their own noise (one system less per sensor in the loop)."""

    def __init__(self, size: int, period_s: float, stream: int):
        self.size, self.period_s, self.stream = int(size), float(period_s), int(stream)
        self._blocks: dict = {}

    def index(self, t: float) -> int:
        return max(0, math.floor(t / self.period_s + _EPS))

    def sample(self, seed: int, k: int) -> np.ndarray:
        block, row = divmod(k, _BLOCK)
        key = (seed, block)
        values = self._blocks.get(key)
        if values is None:
            if len(self._blocks) > 64:  # long runs: keep the cache small
                self._blocks.clear()
            rng = np.random.default_rng([seed, self.stream, block])
            values = self._blocks[key] = rng.standard_normal((_BLOCK, self.size))
        return values[row]


class WhiteNoiseSource(LeafSystem):
    """Unit Gaussian white noise, ``size`` samples held for ``period_s``.

    .. pydrake_system::

        name: WhiteNoiseSource
        output_ports:
        - noise

    Parameter: ``[seed]``. ``stream`` tells sources with the same seed apart.
    """

    def __init__(self, size: int, period_s: float, seed: int, stream: int):
        super().__init__()
        self._stream = NoiseStream(size, period_s, stream)
        self.size, self.period_s, self.stream = self._stream.size, self._stream.period_s, \
            self._stream.stream
        self.seed_index = self.DeclareNumericParameter(BasicVector([float(seed)]))
        self.DeclareVectorOutputPort("noise", self.size, self._calc,
                                     prerequisites_of_calc={self.time_ticket(),
                                                            self.numeric_parameter_ticket(
                                                                NumericParameterIndex(
                                                                    self.seed_index))})

    def set_seed(self, context, seed: int) -> None:
        """Change the seed in ``context`` (this system's own)."""
        context.get_mutable_numeric_parameter(self.seed_index).SetAtIndex(0, float(seed))

    def sample(self, seed: int, k: int) -> np.ndarray:
        return self._stream.sample(seed, k)

    def _calc(self, context, output):
        seed = int(context.get_numeric_parameter(self.seed_index).GetAtIndex(0))
        output.SetFromVector(self._stream.sample(seed, self._stream.index(context.get_time())))
