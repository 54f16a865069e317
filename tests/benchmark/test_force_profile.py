"""The force-profile statistics: the contact window skips the start transient, the profiles are
resampled to normalised contact time, the summary is per episode (mean and spread over episodes)."""

import numpy as np
import pytest

from lerobot_equicontact.benchmark import force_profile as fp


def _episode(seed, n_free, n_contact, fz, mz, transient=True, success=True):
    w = np.zeros((n_free + n_contact, 6))
    if transient:
        w[:3, 2] = 8.0  # the tool's inertial load on the F/T when the first command accelerates it
    w[n_free:, 2] = fz
    w[n_free:, 5] = mz
    return {"seed": seed, "success": success, "wrench": w.tolist()}


def test_contact_window_skips_the_start_transient_and_ends_with_the_episode():
    ep = np.asarray(_episode(0, 12, 30, -4.0, 0.2)["wrench"])
    assert fp.contact_window(ep) == (12, 42)
    assert fp.contact_window(np.asarray(_episode(0, 40, 0, 0.0, 0.0)["wrench"])) is None  # transient only


def test_profiles_on_normalised_time_and_per_episode_summary():
    prof = {"name": "m", "episodes": [_episode(0, 12, 30, -4.0, 0.2), _episode(1, 20, 61, -6.0, 0.4, success=False),
                                      _episode(2, 40, 0, 0.0, 0.0)]}
    p = fp.normalized_profiles(prof, bins=11)
    assert p["s"][0] == 0.0 and p["s"][-1] == 1.0 and p["fz"].shape == p["m"].shape == (2, 11)
    np.testing.assert_allclose(p["fz"].mean(0), -5.0)
    np.testing.assert_allclose(p["fz"].std(0), 1.0)
    np.testing.assert_allclose(p["m"].mean(0), 0.3)
    s = fp.summarize(prof)
    assert (s["successes"], s["episodes"], s["in_contact"]) == (2, 3, 2)
    assert s["peak_fz_mean"] == pytest.approx(5.0) and s["peak_fz_std"] == pytest.approx(1.0)
    assert s["mean_fz_mean"] == pytest.approx(5.0) and s["peak_m_mean"] == pytest.approx(0.3)


def test_plot_writes_a_png(tmp_path):
    prof = {"a": {"name": "A", "episodes": [_episode(0, 12, 30, -4.0, 0.2)]},
            "b": {"name": "B", "episodes": [_episode(0, 12, 30, -2.0, 0.1), _episode(1, 15, 20, -3.0, 0.1)]}}
    fp.plot(prof, tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 1000
