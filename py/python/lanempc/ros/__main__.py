"""``python -m lanempc.ros [--ros-args -p name:=value ...]``: the lanempc node."""

import sys

from lanempc.ros import main

if __name__ == "__main__":  # not when imported (mypy.stubtest imports every module)
    main(sys.argv)
