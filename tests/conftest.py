import sys
from pathlib import Path

# the checkout's packages before any installed copy (CI installs the project non-editable)
ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
