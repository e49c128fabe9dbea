import sys

from trainers.neat.command import main

sys.exit(main())
