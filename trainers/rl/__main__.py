import sys

from trainers.rl.trainer import main

sys.exit(main())
