import sys

from trainers.marl.trainer import main

sys.exit(main())
