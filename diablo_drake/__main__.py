import sys

from diablo_drake.entry import main

sys.exit(main())
