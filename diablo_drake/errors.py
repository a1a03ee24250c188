"""The base class of bad input: :class:`InputError`.

Every error that says the user's input is wrong (a config file or value, a command-line
flag, a design's parameters, an output path) derives from it, with a message of one line
that names the field or the path. The command line prints that line and exits 2; any other
exception is a bug.
"""


class InputError(ValueError):
    """Bad input from the user; the message names the file, field or flag and says why."""
