import pytest

pytest.importorskip("matplotlib")

from ballbeam_gym.controllers import DSC, LQR

from ballbeam_gym.lab.plots import case_figures
from ballbeam_gym.lab.rollout import rollout


def test_case_figures_keep_more_than_ten_policies_apart(tmp_path):
    import matplotlib.pyplot as plt

    dsc, lqr = (rollout(c, case=2, episode_seconds=0.2) for c in (DSC(), LQR()))
    trajectories = {f"p{k}": (dsc if k % 2 else lqr) for k in range(12)}
    drawn = []
    original = plt.Axes.plot

    def spy(ax, *args, **kwargs):
        if "label" in kwargs and kwargs["label"].startswith("p"):
            drawn.append((kwargs["label"], kwargs.get("color"), kwargs.get("linestyle")))
        return original(ax, *args, **kwargs)

    plt.Axes.plot = spy
    try:
        paths = case_figures(trajectories, 2, "sim", tmp_path, x3_stop=0.095)
    finally:
        plt.Axes.plot = original
    assert {p.name for p in paths} == {
        f"case2_sim_{n}.png" for n in ("ball", "beam", "voltage", "f")
    }
    assert all(p.stat().st_size > 0 for p in paths)
    styles = {label: (colour, style) for label, colour, style in drawn if colour is not None}
    assert len(styles) == 12 and len(set(styles.values())) == 12  # no two policies look alike
