"""Protocol v2's clean splits: which seeds and which features each split may hold.

* ``test`` shares no reset seed with ``validation``, ``stress``, the tuner's episodes or the
  trainer's envs, and ``validation`` none with the tuner's;
* every ``validation``/``test`` episode lies outside the training and tuning distribution
  (``distribution.BOX``) in its category's feature by at least the category's documented margin,
  and inside it in every other feature; ``stress`` likewise in each of its categories, further out;
* a motor mismatch scales K_t and K_b by one factor and R_a by another;
* the ranked suites hold the power-consistent plant;
* the suites say what they are for (``test`` never for a choice, ``holdout`` used in design).

The features are read back from the episodes' plain data, not from the code that drew them.
"""

import collections
import dataclasses

import pytest
import yaml
from ballbeam_gym.agents import available, seeds
from ballbeam_gym.agents.train import CONFIG_DIR

from ballbeam_gym.lab import distribution, tuning
from ballbeam_gym.lab.distribution import BOX
from ballbeam_gym.lab.suites import CATEGORIES, FINGERPRINTS, STRESS_RANGES, get_suite, margins
from ballbeam_gym.params import BallBeamParams

TABLE = BallBeamParams()
#: The suites store every number rounded to 6 decimals (the ball's radius to 7).
ROUNDING = 5e-7
#: The training seeds of the shipped families (``ballbeam-train --config ... --seeds 0-4``).
FAMILY_SEEDS = range(5)
#: What each category's feature is called in BOX (the motor has two factors).
BOX_KEYS = {
    "x1": ("x1",), "x2": ("x2",), "ball_mass": ("ball_mass",), "ball_radius": ("ball_radius",),
    "target": ("target",), "motor": ("motor_constant", "armature_resistance"),
    "delay_steps": ("delay_steps",), "pulse_magnitude": ("pulse_magnitude",),
}  # fmt: skip
#: How far a stored value can be from the drawn one: the rounding, over the scale of a factor.
TOLERANCE = collections.defaultdict(
    lambda: ROUNDING + 1e-12,
    motor_constant=ROUNDING / TABLE.K_t + 1e-12,
    armature_resistance=ROUNDING / TABLE.R_a + 1e-12,
    delay_steps=0.0,
)


@pytest.fixture(scope="module")
def built():
    names = ("validation", "test", "stress", "holdout", "paper", "tracking", "tracking-causal")
    return {name: get_suite(name) for name in names}


@pytest.fixture(scope="module")
def tuning_episodes():
    return tuning.tuning_episodes()


def _features(e) -> dict[str, float]:
    """An episode's features in the names of BOX (pulse and motor only where it has them)."""
    out = {
        "x1": e.x0[0], "x2": e.x0[1], "x3": e.x0[2], "x4": e.x0[3],
        "ball_mass": e.ball["mass"], "ball_radius": e.ball["radius"], "target": e.target,
    }  # fmt: skip
    if e.disturbance is not None:
        out["pulse_magnitude"] = abs(e.disturbance["magnitude"])
    if e.params is not None:
        out["motor_constant"] = e.params["K_t"] / TABLE.K_t
        out["armature_resistance"] = e.params["R_a"] / TABLE.R_a
    if e.rig is not None:
        out["delay_steps"] = e.rig.get("delay_steps", 0)
    return out


def _outside_by(value: float, key: str) -> float:
    """How far ``value`` lies outside BOX[key] (negative: inside)."""
    low, high = BOX[key]
    return max(low - value, value - high)


def _within(value: float, ranges, tolerance: float) -> bool:
    return any(low - tolerance <= value <= high + tolerance for low, high in ranges)


def _margin_of(feature: str, ranges) -> float:
    """The least distance of ``ranges`` from BOX, over every BOX key of the feature."""
    out = []
    for key in BOX_KEYS[feature]:
        low, high = BOX[key]
        for a, b in ranges:
            assert b <= low or a >= high, (feature, (a, b), "overlaps the box")
            out.append(low - b if b <= low else a - high)
    return min(out)


def _categories(e) -> list[str]:
    """A stress episode's categories: its first tag, ``"+"``-joined."""
    return e.tags[0].split("+")


# --- seeds -------------------------------------------------------------------------------------------
def test_the_tuner_draws_its_episodes_with_its_own_seeds(tuning_episodes):
    assert [e.seed for e in tuning_episodes] == [
        tuning.TUNING_SEED + i for i in range(tuning.EPISODES_PER_TRIAL)
    ]


@pytest.mark.parametrize("name", ["validation", "test", "stress", "holdout", "tracking"])
def test_a_suites_seeds_are_distinct(built, name):
    found = [e.seed for e in built[name].episodes]
    assert len(set(found)) == len(found)


def test_the_test_suite_shares_no_seed_with_any_other_split(built, tuning_episodes):
    test = {e.seed for e in built["test"].episodes}
    assert len(test) == 240
    for name, suite in built.items():
        if name != "test":
            assert not test & {e.seed for e in suite.episodes}, name
    assert not test & {e.seed for e in tuning_episodes}
    validation = {e.seed for e in built["validation"].episodes}
    assert not validation & {e.seed for e in tuning_episodes}
    assert not validation & {e.seed for e in built["stress"].episodes}


def test_no_ranked_suite_shares_a_seed_with_the_trainers_envs(built):
    # The trainer seeds its vector env with the training seed: row i resets with seed + i.
    n_envs = [yaml.safe_load(p.read_text())["n_envs"] for p in sorted(CONFIG_DIR.glob("*.yml"))]
    assert len(n_envs) >= 5 and all(isinstance(n, int) and n > 0 for n in n_envs)
    shipped = {s for family in available() for s in seeds(family)}
    assert shipped and shipped <= set(FAMILY_SEEDS), "a family trained with other seeds"
    # Seeds 0-4, row i of up to max(n_envs) rows at seed + i: none of 0 .. 4 + max(n_envs).
    training = set(range(max(FAMILY_SEEDS) + max(n_envs) + 1))
    for name in ("validation", "test", "stress"):
        assert not training & {e.seed for e in built[name].episodes}, name


# --- features outside the box ----------------------------------------------------------------------
def test_every_category_has_a_positive_margin():
    table = margins()
    assert set(table) == set(CATEGORIES)
    for category, (feature, ranges) in CATEGORIES.items():
        absolute, relative = table[category]
        if not feature:
            assert category == "in-distribution" and ranges == () and table[category] == (0, 0)
            continue
        assert absolute > 0 and relative > 0, category
        # The documented margin is the distance of the ranges from every BOX key of the feature.
        assert absolute == pytest.approx(_margin_of(feature, ranges), abs=1e-12), category
        low, high = BOX[BOX_KEYS[feature][0]]
        assert relative == pytest.approx(absolute / (high - low), rel=1e-12), category


def test_stress_ranges_lie_at_least_as_far_out_as_the_categories():
    assert set(STRESS_RANGES) == set(CATEGORIES) - {"in-distribution"}
    for category, ranges in STRESS_RANGES.items():
        feature = CATEGORIES[category][0]
        assert _margin_of(feature, ranges) >= margins()[category][0] > 0, category


@pytest.mark.parametrize(("name", "per_category"), [("validation", 12), ("test", 24)])
def test_every_v2_episode_lies_outside_the_box_in_its_category_alone(built, name, per_category):
    suite = built[name]
    assert collections.Counter(e.tags[0] for e in suite.episodes) == dict.fromkeys(
        CATEGORIES, per_category
    )
    table = margins()
    for e in suite.episodes:
        category = e.tags[0]
        feature, ranges = CATEGORIES[category]
        values = _features(e)
        moved = BOX_KEYS.get(feature, ())
        for key in moved:
            assert key in values, (name, e.index, key)
            distance = _outside_by(values[key], key)
            assert distance >= table[category][0] - TOLERANCE[key], (name, e.index, key, distance)
            assert _within(values[key], ranges, TOLERANCE[key]), (name, e.index, key)
        for key, value in values.items():  # one feature moved out; the others are draws inside
            if key not in moved:
                assert _outside_by(value, key) <= TOLERANCE[key], (name, e.index, key, value)


def test_every_stress_episode_lies_outside_the_box_in_each_of_its_categories(built):
    suite = built["stress"]
    counts = collections.Counter()
    for e in suite.episodes:
        picked = _categories(e)
        assert list(e.tags[1 : 1 + len(picked)]) == picked, e.index
        assert len(set(picked)) == len(picked) and set(picked) <= set(STRESS_RANGES), e.index
        # Three at once; two where light and heavy were both drawn (heavy is dropped then).
        assert len(picked) == 3 or (len(picked) == 2 and "light" in picked), e.index
        assert not {"light", "heavy"} <= set(picked), e.index
        counts.update(picked)
        values = _features(e)
        moved = set()
        for category in picked:
            feature = CATEGORIES[category][0]
            ranges = STRESS_RANGES[category]
            for key in BOX_KEYS[feature]:
                moved.add(key)
                distance = _outside_by(values[key], key)
                assert distance >= _margin_of(feature, ranges) - TOLERANCE[key], (e.index, key)
                assert _within(values[key], ranges, TOLERANCE[key]), (e.index, key)
        for key, value in values.items():
            if key not in moved:
                assert _outside_by(value, key) <= TOLERANCE[key], (e.index, key, value)
    assert set(counts) == set(STRESS_RANGES)  # every category is stressed somewhere


# --- the motor and the plant -----------------------------------------------------------------------
def _motor_episodes(built, source):
    if source == "draw_episodes(200)":
        return distribution.draw_episodes(200)
    return list(built[source].episodes)


@pytest.mark.parametrize("source", ["validation", "test", "stress", "draw_episodes(200)"])
def test_a_motor_mismatch_keeps_k_t_equal_to_k_b_and_draws_r_a_apart(built, source):
    episodes = [e for e in _motor_episodes(built, source) if e.params is not None]
    assert len(episodes) >= 100, source
    separate = 0
    for e in episodes:
        assert set(e.params) == {"K_t", "K_b", "R_a"}, (source, e.index)
        k_t, k_b = e.params["K_t"] / TABLE.K_t, e.params["K_b"] / TABLE.K_b
        assert abs(k_t - k_b) <= ROUNDING / TABLE.K_t + ROUNDING / TABLE.K_b + 1e-12, (
            source, e.index, e.params,
        )  # fmt: skip
        separate += abs(e.params["R_a"] / TABLE.R_a - k_t) > 1e-3
    assert separate >= 0.9 * len(episodes), (source, separate, len(episodes))


@pytest.mark.parametrize("name", ["validation", "test", "stress"])
def test_the_ranked_suites_hold_the_power_consistent_plant(built, name):
    episodes = built[name].episodes
    assert {e.model for e in episodes} == {None, "consistent"}
    consistent = [e for e in episodes if e.model == "consistent"]
    assert len(consistent) >= len(episodes) // 10, name
    assert all(("consistent" in e.tags) == (e.model == "consistent") for e in episodes)


# --- what the suites say they are ------------------------------------------------------------------
def test_the_suites_say_which_split_they_are(built):
    test = built["test"]
    assert (test.split, test.version, len(test.episodes)) == ("test", "2", 240)
    assert "never used for any choice" in test.description
    assert built["validation"].split == "validation"
    assert "design choice" in built["validation"].description
    assert built["stress"].split == "stress"
    holdout = built["holdout"]
    assert (holdout.version, holdout.split) == ("1", "")
    assert "design choices were made on it" in holdout.description


def test_a_suites_fingerprint_hashes_its_episodes_only(built):
    holdout = built["holdout"]
    assert (
        holdout.fingerprint()
        == FINGERPRINTS["holdout"][1]
        == ("7c3b6322849c912f00b9f0e8d8ccf1ca9d59ee711e88688326f3b7d1efeedc49")
    )
    other = dataclasses.replace(holdout, description="another line", split="test")
    assert other.fingerprint() == holdout.fingerprint()
    cut = dataclasses.replace(holdout, episodes=holdout.episodes[:-1])
    assert cut.fingerprint() != holdout.fingerprint()
