"""`python -m armpose.opensim`: the command of armpose.osim (model and motion export).

The implementation lives in armpose.osim so that nothing in the package can be mistaken
for the `opensim` bindings themselves.
"""
import sys

from armpose.osim import main

if __name__ == '__main__':
    sys.exit(main())
