import sys

from diablo_drake.__main__ import main

sys.exit(main())
