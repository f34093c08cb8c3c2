import sys

from .leader import main

sys.exit(main())
