import sys

from lmorph.cli import main

sys.exit(main())
