"""Property-based mutation of genuine certificate files (issue #16).

Over the genuine certificates of every form (tests/data/certificates/), mutate one field (a random
JSON path: a number scaled / negated / zeroed / made huge, tiny, NaN, a bool or a string; a key
dropped or added; a list element duplicated, a list truncated; a form, kind or verdict renamed;
two matrices swapped; a value nested deeper), recompute the digest, run ``gainsynth verify``.

The rule (``mutation_engine.judge``): exit 0 only when every claim of the mutated file follows from
the genuine file's claims (same gains, no larger L / L_dot, no new certified / infeasible verdict,
claimed ||S||, ||Z|| bounds no smaller); otherwise exit 1 or 2; never 3; never more than 5 s.
benchmarks/mutation.py runs the same engine over >= 10,000 files.
"""
from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import mutation_engine as E


@pytest.fixture(scope="module")
def verifier():
    v = E.Verifier(timeout=2 * E.TIME_LIMIT)
    yield v
    v.close()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("mutation")


#: no shrinking: the example is a seed (shrinking it means nothing) and a hang costs 10 s per step
@settings(max_examples=60, derandomize=True, deadline=None, phases=[Phase.explicit, Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(E.GENUINE), seed=st.integers(0, 2**32 - 1))
def test_one_field_mutation_never_verifies_a_tighter_claim(verifier, workdir, name, seed):
    gen = E.genuine(name)
    mut, desc = E.mutate(gen, random.Random(seed))
    path = E.write(mut, workdir / "mutated.json")
    outcome = verifier.verify(path)
    verdict, why = E.judge(outcome, mut, gen)
    assert verdict.startswith("ok"), f"{name}: {desc}: {verdict} ({why}); {outcome}"


# ---------------------------------------------------------------- the rule and the engine can fail
class _O(E.Outcome):
    def __init__(self, code, seconds=0.01, err=""):
        super().__init__(code, "", err, seconds)


def test_rule_refuses_exit_0_on_a_tighter_or_foreign_claim():
    gen = E.genuine("paper-3state")
    assert E.judge(_O(0), gen, gen)[0] == "ok-0-equivalent"
    tighter = E.genuine("paper-3state")
    tighter["methods"]["ellipsoid"]["data"]["claimed"]["S_norm"] *= 1 - 1e-12
    assert E.judge(_O(0), tighter, gen)[0] == "FALSE-ACCEPT"
    assert E.judge(_O(1), tighter, gen)[0] == "ok-1"
    weaker = E.genuine("paper-3state")
    weaker["methods"]["ellipsoid"]["data"]["claimed"]["Z_norm"] *= 2
    assert E.judge(_O(0), weaker, gen)[0] == "ok-0-weaker"
    other = E.genuine("paper-3state")
    other["gains_exact"]["k1"] = "31"
    assert E.judge(_O(0), other, gen)[0] == "FALSE-ACCEPT"
    bigger_L = E.genuine("paper-3state")
    bigger_L["disturbance"]["L"] *= 1.5
    assert E.judge(_O(0), bigger_L, gen)[0] == "FALSE-ACCEPT"
    stringy = E.genuine("paper-3state")
    stringy["methods"]["ellipsoid"]["data"]["claimed"]["S_norm"] = "nan"
    assert E.judge(_O(0), stringy, gen)[0] == "ACCEPT-MALFORMED"
    new_verdict = E.genuine("gsta-10-2-5-0")
    new_verdict["methods"]["prop1"] = {"verdict": "infeasible", "reason": "", "data": None}
    assert E.judge(_O(0), new_verdict, E.genuine("gsta-10-2-5-0"))[0] == "FALSE-ACCEPT"
    assert E.judge(_O(3, err="internal error: x"), gen, gen)[0] == "EXIT-3"
    assert E.judge(_O(2, err="error: a\nerror: b\n"), gen, gen)[0] == "BAD-EXIT"
    assert E.judge(_O(1, seconds=E.TIME_LIMIT + 1), gen, gen)[0] == "SLOW"
    assert E.judge(E.Outcome(None, "", "", 30, timed_out=True), gen, gen)[0] == "TIMEOUT"


def test_mutations_change_the_file_and_cover_every_kind():
    rnd = random.Random(7)
    kinds, changed = set(), 0
    for _ in range(600):
        name = rnd.choice(E.GENUINE)
        gen = E.genuine(name)
        mut, desc = E.mutate(gen, rnd)
        changed += mut != gen
        kinds.add(desc.split(": ", 1)[1].split(" ")[0] if ": " in desc else desc.split(" ")[0])
    assert changed >= 570, changed
    for k in ("scale-tiny-tighter", "negate", "zero", "huge", "nan-string", "bool", "exponent-bomb", "drop",
              "add", "duplicate", "truncate", "string", "nest", "swap", "type"):
        assert any(x.startswith(k) for x in kinds), (k, sorted(kinds))
