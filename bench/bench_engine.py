"""Engine benchmark script: same as `kneeexo bench` (figures in JSON)."""

import sys

from kneeexo.benchmarks import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
