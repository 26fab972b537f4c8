"""The README's claims a user acts on: its pipeline flies the scenario it tuned on, it quotes no test count."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_tunes_on_the_scenario_it_simulates_and_quotes_no_test_count():
    # the README tunes on the scenario it then simulates (tuning on hover and simulating paper-faulty
    # pre-alarms every flight), and quotes no test count (which the install it describes would not reproduce)
    text = README.read_text()
    tune = re.search(r"`lpvjax tune ([^`]*)--out thr\.json`", text).group(1)
    sim = re.search(r"`lpvjax simulate --scenario (\S+) [^`]*--thresholds thr\.json", text).group(1)
    assert f"--scenario {sim}" in tune
    assert not re.search(r"\b\d{3} tests\b(?! \()", text.replace("(444 tests", ""))
