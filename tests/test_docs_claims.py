"""Every number the docs quote from a run is the number a fresh run gives (docs/claims.py has the list)."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
_spec = importlib.util.spec_from_file_location("docs_claims", ROOT / "docs" / "claims.py")
claims = importlib.util.module_from_spec(_spec)
sys.modules["docs_claims"] = claims  # dataclasses look their module up while the module runs
_spec.loader.exec_module(claims)


def _params(slow: bool):
    return [
        pytest.param(c, id=c.name, marks=[pytest.mark.slow] if slow else []) for c in claims.CLAIMS if c.slow == slow
    ]


@pytest.mark.parametrize("claim", _params(slow=False) + _params(slow=True))
def test_the_page_states_what_a_fresh_run_gives(claim):
    stated, fresh = claim.stated(), claim.values()
    fix = "python docs/claims.py --write puts the fresh numbers in"
    assert claim.agrees(stated, fresh), f"{claim.page}: states {stated}, a fresh run gives {fresh}: {fix}"


def test_a_claim_rewrites_only_its_numbers(tmp_path, monkeypatch):
    page = tmp_path / "page.md"
    page.write_text("Before. The robot stops 12.3 cm short, 4 mm wide. After.\n", encoding="utf-8")
    monkeypatch.setattr(claims, "DOCS", tmp_path)
    claim = claims.Claim("t", "page.md", r"stops (\d+\.\d) cm short, (\d+) mm wide", lambda: ("7.0", "5"))
    assert claim.stated() == ("12.3", "4")
    assert claim.write(claim.values())
    assert page.read_text(encoding="utf-8") == "Before. The robot stops 7.0 cm short, 5 mm wide. After.\n"
    assert not claim.write(claim.values())  # nothing left to change


def test_the_worlds_table_in_the_docs_is_the_stored_run_s():
    """docs/irsim.md's worlds table is summary_table of the CSV it cites, line for line (no hand-copied figure)."""
    import csv

    from hqp.bench.worlds import WorldRun, summary_table

    def value(text, kind):
        return None if text == "" else kind(text)

    rows = []
    with (ROOT / "docs" / "bench" / "worlds" / "seeds_1-3.csv").open() as f:
        for r in csv.DictReader(f):
            rows.append(
                WorldRun(
                    r["family"],
                    int(r["seed"]),
                    r["driver"],
                    int(r["robots"]),
                    value(r["arrived"], int),
                    value(r["collided"], int),
                    value(r["all_arrived_at"], float),
                    value(r["min_gap"], float),
                    value(r["step_time"], float),
                    r["note"],
                )
            )
    page = (ROOT / "docs" / "irsim.md").read_text()
    for line in summary_table(rows).splitlines():
        assert line in page, line


def test_a_tolerance_allows_the_stated_spread_and_no_more():
    claim = claims.Claim("t", "page.md", "", lambda: (), tolerance=(0.02, 0.3))
    assert claim.agrees(("6.95", "0.5"), ("6.93", "0.7"))
    assert not claim.agrees(("6.95", "0.5"), ("6.92", "0.7"))
    assert not claim.agrees(("6.95", "0.5"), ("6.95", "0.9"))
    assert not claims.Claim("t", "page.md", "", lambda: ()).agrees(("6.95",), ("6.94",))  # exact without one
