"""Benchmark: baseline dataset views, the CompACT ``world_wrench`` env frame, the command end to end."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import csv  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from lerobot_equicontact.datasets import schema  # noqa: E402
from lerobot_equicontact.datasets.baselines import make_baseline_view, view_features  # noqa: E402
from lerobot_equicontact.datasets.synthetic import write_synthetic_world_dataset  # noqa: E402

torch.set_num_threads(1)


def _data(root: Path) -> pd.DataFrame:
    return pd.concat([pd.read_parquet(p) for p in sorted((root / "data").glob("*/*.parquet"))], ignore_index=True)


def _stack(df: pd.DataFrame, key: str) -> np.ndarray:
    return np.stack(df[key].values).astype(np.float64)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    base = tmp_path_factory.mktemp("bench_views")
    return write_synthetic_world_dataset("local/world", base / "world", num_episodes=3, num_frames=12, image_size=32, seed=3)


@pytest.mark.parametrize("target", ["world_pose", "world_pose_wrench"])
def test_baseline_view_is_a_slice_of_the_world_dataset(world, tmp_path, target):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in world.rglob("*") if p.is_file()}
    out = make_baseline_view(target, "local/world", f"local/{target}", root=world, output_root=tmp_path / target)
    src, dst = _data(world), _data(out)
    world_state, action = _stack(src, schema.STATE), _stack(src, schema.ACTION)
    state, wrench = world_state[:, schema.STATE_SLICES["pose"]], world_state[:, schema.STATE_SLICES["wrench"]]
    new_state, new_action = _stack(dst, schema.STATE), _stack(dst, schema.ACTION)
    if target == "world_pose":
        assert new_state.shape == (len(src), 9) and new_action.shape == (len(src), 9)
        np.testing.assert_allclose(new_state, state, atol=1e-6)
        np.testing.assert_allclose(new_action, action[:, :9], atol=1e-6)
    else:
        assert new_state.shape == (len(src), 15) and new_action.shape == (len(src), 15)
        np.testing.assert_allclose(new_state[:, :9], state, atol=1e-6)
        np.testing.assert_allclose(new_state[:, 9:], wrench, atol=1e-6)
        np.testing.assert_allclose(new_action, action, atol=1e-6)
    # the dataset opens, shapes and recomputed stats match the new columns, videos are copied unchanged
    ds = LeRobotDataset(f"local/{target}", root=out)
    assert tuple(ds.meta.features[schema.STATE]["shape"]) == (new_state.shape[1],)
    assert ds.meta.features[schema.STATE]["names"][:9] == list(schema.POSE_NAMES)
    assert schema.REFERENCE_POSE not in ds.meta.features and schema.WRENCH not in ds.meta.features
    assert tuple(ds.meta.features[schema.ACTION]["shape"]) == (new_action.shape[1],)
    np.testing.assert_allclose(np.asarray(ds.meta.stats[schema.STATE]["mean"]), new_state.mean(0), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.asarray(ds.meta.stats[schema.ACTION]["max"]), new_action.max(0), rtol=1e-5, atol=1e-6)
    item = ds[len(ds) - 1]
    assert item[schema.STATE].shape == (new_state.shape[1],) and item[schema.ACTION].shape == (new_action.shape[1],)
    np.testing.assert_allclose(item[schema.STATE].numpy(), new_state[-1], atol=1e-6)
    for v in (world / "videos").rglob("*.mp4"):
        assert (out / v.relative_to(world)).read_bytes() == v.read_bytes()
    after = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in world.rglob("*") if p.is_file()}
    assert after == before, "the source dataset must stay untouched"


def test_baseline_view_rejects_non_world_datasets():
    feats = {schema.STATE: {"dtype": "float32", "shape": [12], "names": [f"e{i}" for i in range(12)]},
             schema.ACTION: {"dtype": "float32", "shape": [15], "names": list(schema.ACTION_NAMES)}}
    with pytest.raises(ValueError, match=r"observation.state: lacks the name\(s\) \['x', 'y'.*equicontact_sim"):
        view_features("world_pose", feats)
    with pytest.raises(ValueError, match="target"):
        view_features("bogus", feats)
    # the older split layout is still read; a trailing gripper column passes through
    split = {schema.STATE: {"dtype": "float32", "shape": [9], "names": list(schema.POSE_NAMES)},
             schema.WRENCH: {"dtype": "float32", "shape": [6], "names": list(schema.WRENCH_NAMES)},
             schema.REFERENCE_POSE: {"dtype": "float32", "shape": [9], "names": list(schema.POSE_NAMES)},
             schema.ACTION: {"dtype": "float32", "shape": [16], "names": list(schema.ACTION_NAMES) + ["gripper.cmd"]}}
    out, _ = view_features("world_pose_wrench", split)
    assert out[schema.STATE]["shape"] == [15] and out[schema.ACTION]["names"][-1] == "gripper.cmd"
    assert set(out) == {schema.STATE, schema.ACTION}


def test_world_wrench_env_frame_feeds_15d_states():
    from lerobot.envs.factory import make_env_pre_post_processors
    from lerobot.envs.utils import preprocess_observation

    from lerobot_equicontact.envs.configs import EquiContactEnvConfig
    from lerobot_equicontact.envs import EquiContactEnv

    cfg = EquiContactEnvConfig(embodiment="floating", image_size=32, policy_frame="world_wrench", preset="flat_ood")
    pre, post = make_env_pre_post_processors(env_cfg=cfg, policy_cfg=None)
    env = EquiContactEnv(**{k: v for k, v in cfg.gym_kwargs.items() if k != "max_episode_steps"})
    try:
        obs, _ = env.reset(seed=5)
        batch = {k: (np.stack([v]) if not isinstance(v, dict) else {c: np.stack([im]) for c, im in v.items()}) for k, v in obs.items()}
        out = pre(preprocess_observation(batch))
    finally:
        env.close()
    state = out[schema.STATE]
    assert state.shape == (1, 15)
    np.testing.assert_allclose(state[0, :9].numpy(), obs["agent_pos"], atol=1e-6)
    np.testing.assert_allclose(state[0, 9:].numpy(), obs["wrench"], atol=1e-5)
    action = {"action": torch.arange(15, dtype=torch.float32)[None]}
    assert torch.equal(post(action)["action"], action["action"])  # the policy's world action goes to the env as is
    with pytest.raises(ValueError, match="policy_frame"):
        EquiContactEnvConfig(policy_frame="world+wrench")


@pytest.mark.slow
def test_benchmark_command_end_to_end(tmp_path):
    """Microscopic budget, one row (CompACT, which exercises the world_wrench frame in lerobot-eval)."""
    from lerobot_equicontact.cli.main import main

    out, results = tmp_path / "bench", tmp_path / "results"
    rc = main(["benchmark", "--budget", "tiny", "--output-dir", str(out), "--results-dir", str(results),
               "--rows", "compact:flat_ood", "--eval-episodes", "2", "--force-episodes", "1", "--jobs", "1"])
    assert rc == 0
    with open(results / "per_episode.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["row"], r["scenario"], r["seed"]) for r in rows] == [("compact", "flat_ood", "1000"), ("compact", "flat_ood", "1001")]
    info = json.loads((out / "eval" / "compact__flat_ood" / "eval_info.json").read_text())
    successes = [bool(s) for t in info["per_task"] for s in t["metrics"]["successes"]]
    assert [bool(int(r["success"])) for r in rows] == successes
    report = (results / "results.md").read_text()
    assert "| CompACT | [World Pose, FT] | [World Pose, Gains] | Flat platform (OOD) |" in report
    assert f"| {sum(successes)} / 2 | 0 / 10 |" in report
    assert "lerobot-eval" in report and "--env.policy_frame=world_wrench" in report
    assert (results / "force_profile.png").stat().st_size > 1000
    with open(results / "force_profile.csv") as f:
        prof = list(csv.DictReader(f))
    assert prof and {r["method"] for r in prof} == {"compact"}
    # a second call resumes: every stage output exists, nothing is retrained
    mtime = (out / "train" / "compact" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").stat().st_mtime
    assert main(["benchmark", "--budget", "tiny", "--output-dir", str(out), "--results-dir", str(results),
                 "--rows", "compact:flat_ood", "--eval-episodes", "2", "--force-episodes", "1"]) == 0
    assert (out / "train" / "compact" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").stat().st_mtime == mtime
    with pytest.raises(ValueError, match="unknown row"):  # a UserError: `lerobot-equicontact` prints one line, exit 2
        main(["--debug", "benchmark", "--budget", "tiny", "--output-dir", str(out), "--rows", "nope:flat_ood"])


def test_benchmark_perception_rows_run_the_full_pipeline(tmp_path):
    """The Diff-EDF rows train the estimator with ``train-edf`` and evaluate with ``--env.reference=diffedf:<ckpt>``;
    the registration row estimates from point clouds. Tiny budget: the numbers mean nothing, the wiring does."""
    from lerobot_equicontact.cli.main import main

    out, results = tmp_path / "bench", tmp_path / "results"
    rows = ["equicontact_diffedf:flat_ood", "equicontact_registration:tilted_30"]
    assert main(["benchmark", "--budget", "tiny", "--output-dir", str(out), "--results-dir", str(results),
                 "--rows", *rows, "--eval-episodes", "1", "--jobs", "1"]) == 0
    edf = out / "train" / "diffedf"
    assert (edf / "model.safetensors").exists() and (edf / "config.json").exists()
    report = (results / "results.md").read_text()
    # the report prints paths relative to --output-dir (tests/benchmark/test_report_paths.py)
    assert "--env.reference=diffedf:train/diffedf" in report and "--env.reference=registration" in report
    assert "train-edf --output-dir train/diffedf" in report
    # the G-CompACT of the CPU budgets trains without reference-noise augmentation, and says so
    assert "--policy.reference_noise=false" in report and "WITHOUT reference-noise augmentation" in report
    for key in ("equicontact_diffedf__flat_ood", "equicontact_registration__tilted_30"):
        info = json.loads((out / "eval" / key / "eval_info.json").read_text())
        assert info["overall"]["n_episodes"] == 1


def test_benchmark_wrist_rows_train_the_localizer_and_attach_it(tmp_path):
    """Issue #13's rows: ``train-localizer``, ``attach-localizer`` onto the EquiContact checkpoint (no second
    training), the 20-scene Diff-EDF for the wrist full-pipeline row; tiny budget, the wiring only."""
    from lerobot_equicontact.cli.main import main

    out, results = tmp_path / "bench", tmp_path / "results"
    rows = ["equicontact_wrist_paper_noise:flat_ood", "equicontact_wrist_diffedf:tilted_30", "equicontact_paper_noise:flat_ood"]
    assert main(["benchmark", "--budget", "tiny", "--output-dir", str(out), "--results-dir", str(results),
                 "--rows", *rows, "--eval-episodes", "1", "--jobs", "1"]) == 0
    wrist = out / "train" / "equicontact_wrist" / "pretrained_model"
    base = out / "train" / "equicontact" / "checkpoints" / "last" / "pretrained_model"
    assert (wrist / "model.safetensors").read_bytes() == (base / "model.safetensors").read_bytes()
    assert "equicontact_wrist_reference_refiner" in (wrist / "policy_preprocessor.json").read_text()
    assert "wrist_reference_refiner" not in (base / "policy_preprocessor.json").read_text()
    assert not (out / "train" / "equicontact_wrist" / "checkpoints").exists()  # attached, not trained
    report = (results / "results.md").read_text()
    assert "coarse reference frames" in report and "train-localizer --output-dir train/localizer" in report
    assert "attach-localizer --policy train/equicontact/checkpoints/last/pretrained_model" in report
    assert "--env.reference=diffedf:train/diffedf2 " in report  # tiny budget: min(20, its 2 scenes)
    assert "--env.reference_position_noise=0.02 --env.reference_rotation_noise_deg=8.0" in report


def test_benchmark_task_rows_collect_train_and_evaluate_each_task(tmp_path):
    """Issue #15's rows: one world dataset per task (``collect --task``), its views, ``lerobot-train``
    with the task's prompt set, ``lerobot-eval --env.task``; the tasks table of the report. Tiny budget:
    the wiring only."""
    from lerobot_equicontact.cli.main import main

    out, results = tmp_path / "bench", tmp_path / "results"
    # (a CompACT row is not in it: its 2-step world-pose model may send a degenerate rotation, which the env refuses)
    rows = ["equicontact_wipe:tilted_30", "equicontact_screw:flat_ood"]
    assert main(["benchmark", "--budget", "tiny", "--output-dir", str(out), "--results-dir", str(results),
                 "--rows", *rows, "--eval-episodes", "1", "--jobs", "1"]) == 0
    assert not (out / "data" / "pih_world").exists()  # no insertion method was asked for
    for task in ("wipe", "screw"):
        assert (out / "data" / f"{task}_ee" / "meta" / "info.json").exists()
        cfg = json.loads((out / "train" / f"equicontact_{task}" / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
        assert cfg["type"] == "gcompact" and cfg["task"] == task
    report = (results / "results.md").read_text()
    assert "collect --task wipe --output-repo-id local/wipe_world" in report
    assert "--dataset.repo_id=local/screw_ee" in report and "--policy.task=wipe" in report
    assert "--env.task=screw" in report and "--env.task=wipe" in report
    assert "additional tasks" in report
    # wiping reports its final erased fraction (the episode's max reward), screwing has none
    assert re.search(r"\| Wiping \| Tilted platform \(30 deg, OOD\) \(`tilted_30`\) \| [01] / 1 \| \d+ % \|", report), report
    assert re.search(r"\| Screwing \| Flat platform \(OOD\) \(`flat_ood`\) \| [01] / 1 \| - \|", report), report
    assert "--policy.inference_backend=onnxruntime" in report  # G-CompACT's rows on ONNX Runtime (the test extra has it)
    # the force profile of the wiping policy (its method was trained in this run; the insertion ones were not)
    assert "| EquiContact (Wiping) | " in report and "| EquiContact | " not in report
    with open(results / "per_episode.csv") as f:
        got = [(r["row"], r["scenario"], float(r["max_reward"])) for r in csv.DictReader(f)]
    assert [g[:2] for g in got] == [("equicontact_wipe", "tilted_30"), ("equicontact_screw", "flat_ood")]
    assert 0.0 <= got[0][2] <= 1.0 and got[1][2] in (0.0, 1.0)


@pytest.mark.slow
def test_benchmark_embodiment_override_runs_the_recipe_on_the_arm(tmp_path):
    """``--embodiment arm``: demonstrations collected on the arm and every row evaluated on it; with
    ``--lighting wrist`` and ``--image-size 40`` in the same run, collected and evaluated under the
    wrist-moving light at that image size."""
    from lerobot_equicontact.cli.main import main

    out, results = tmp_path / "bench", tmp_path / "results"
    assert main(["benchmark", "--budget", "tiny", "--embodiment", "arm", "--lighting", "wrist", "--image-size", "40",
                 "--output-dir", str(out),
                 "--results-dir", str(results), "--rows", "equicontact_gt:flat_ood", "--eval-episodes", "1",
                 "--no-force-profile", "--jobs", "1"]) == 0
    report = (results / "results.md").read_text()
    collect = next(line for line in report.splitlines() if line.startswith("lerobot-equicontact collect"))
    evals = [line for line in report.splitlines() if line.startswith("lerobot-eval")]
    assert "--embodiment arm" in collect and evals and all("--env.embodiment=arm" in e for e in evals)
    assert "--lighting wrist" in collect and all("--env.lighting=wrist" in e for e in evals)
    assert "--image-size 40" in collect and all("--env.image_size=40" in e for e in evals)
    assert "arm embodiment" in report and "lighting: wrist" in report and "two 40x40 wrist cameras" in report
    info = json.loads((out / "data" / "pih_world" / "meta" / "info.json").read_text())
    assert info["robot_type"] == "equicontact_pih_arm"  # the demonstrations were recorded on the arm
