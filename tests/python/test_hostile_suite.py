"""The hostile campaign at the edges (tests/python/hostile_campaign.py): >= 10^4
seeded calls over the loaders, the simulator's and bindings' edges, every
`freewrist` option, `freewrist-rt` and `freewrist replay` on mutated logs (2 % of
the cases, ~240, each a subprocess: about two minutes), each in a worker process so that a
crash or a hang is counted against its case. Zero bad outcomes is the
promise of docs/reliability.md. FREEWRIST_HOSTILE_SEED / _CASES run another
campaign (the table is printed with -s)."""

import os

import pytest

from hostile_campaign import BAD, campaign, table

SEED = int(os.environ.get("FREEWRIST_HOSTILE_SEED", "1"))
CASES = int(os.environ.get("FREEWRIST_HOSTILE_CASES", "12000"))


@pytest.mark.slow
def test_the_hostile_campaign_finds_nothing():
    result = campaign(SEED, CASES)
    print(table(result))
    counted = sum(result["counts"].values())
    assert counted == CASES >= 10**4, table(result)
    for family in ("loader", "api", "cli", "rt", "replay"):  # every family ran, each with refusals to make
        assert result["counts"].get((family, "refused"), 0) > 0, table(result)
    assert not result["bad"], table(result)
    assert not any(result["counts"].get((f, o), 0) for f in ("loader", "api", "cli", "rt", "replay")
                   for o in BAD)
    assert result["counts"].get(("replay", "accepted"), 0) > 0, table(result)  # valid logs still replay
