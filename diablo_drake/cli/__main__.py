import sys

from diablo_drake.cli import main

sys.exit(main())
