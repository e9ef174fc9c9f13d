"""Which runs count as heaps (``min_heap_fraction``): the fraction is of the spheres a run
poured, not of the most it could feed. The paper preset stops its feed once the heap's foot
reaches the rim, so a flowing material pours ~15 000 of its 60 000; a study-box campaign's
run (docs/campaigns/study) poured 14 700 and kept 14 313 on the disc."""

from __future__ import annotations

from demcal.calibrate.runs import is_heap, poured, why_missing


def _summary(n_particles, n_inserted, n_heap, angle=30.0):
    return {"n_particles": n_particles, "n_inserted": n_inserted, "n_heap": n_heap,
            "responses": {"angle_deg": angle}}


def test_a_feed_stopped_at_the_rim_is_judged_on_what_it_poured():
    s = _summary(60000, 9000, 8800)          # 15 % of the most it may feed, 98 % of what it poured
    assert poured(s) == 9000
    assert is_heap(s, 0.2)
    assert why_missing(s, None, "angle_deg", 0.2) is None


def test_spheres_that_rolled_off_or_stayed_in_the_funnel_are_no_heap():
    rolled_off = _summary(1000, 1000, 150)    # 85 % off the disc
    jammed = _summary(60000, 60000, 5000)     # poured into the funnel, stuck there
    for s in (rolled_off, jammed):
        assert not is_heap(s, 0.2)
        why = why_missing(s, None, "angle_deg", 0.2)
        assert why.startswith("no heap:") and f"of {s['n_inserted']} poured" in why


def test_without_a_poured_count_the_particle_count_is_used():
    s = {"n_particles": 1000, "n_heap": 300, "responses": {"angle_deg": 40.0}}
    assert poured(s) == 1000 and is_heap(s, 0.2) and not is_heap(s, 0.4)
    assert is_heap({"responses": {"angle_deg": 40.0}}, 0.2)   # a command scene's result
