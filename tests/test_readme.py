"""The README's Python example runs as printed, and its own law tracks."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_use_from_python_example_runs(capsys):
    text = README.read_text()
    section = text[text.index("## Use from Python") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    mine = namespace["mine"]
    assert not mine.fell and mine.metrics["controller"] == "Pursuit"
    # A pursuit law lags a turning reference, but a working one stays within a metre
    # on paper-1 (which starts on the path); a sign error or a stale command diverges.
    assert mine.metrics["max_position_error_m"] < 1.0
    assert "Pursuit" in capsys.readouterr().out
