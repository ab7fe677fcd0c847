import sys

from gear_dynamics.cli import main

sys.exit(main())
