import sys

from trainers.reproduce.run import main

sys.exit(main())
