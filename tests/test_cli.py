"""Configs compose, the command line runs, and bad input gets a clear error with nothing written."""

import functools
import sys
from importlib import resources
from pathlib import Path

import pandas as pd
import pytest
from conftest import Forked, python_m
from omegaconf import OmegaConf

from replicate import cli, main_job, schema, validation
from replicate.compose import compose_experiment
from replicate.errors import ConfigError, RewardError
from replicate.experiments import EXPERIMENTS as REGISTRY
from replicate.jobs import build_node, validate
from replicate.run import already_done, execute, is_complete, run, write

EXPERIMENTS = sorted(
    p.name[:-5] for p in resources.files("replicate.conf").joinpath("exp").iterdir() if p.name.endswith(".yaml")
)


def compose_exp(name, *overrides):
    return compose_experiment(name, overrides)


@functools.cache
def composed(name):
    """``compose_exp(name)``, composed once per test process and read-only: the tests that
    only read an experiment's default config share it."""
    cfg = compose_exp(name)
    OmegaConf.set_readonly(cfg, True)
    return cfg


def test_every_experiment_config_is_in_the_registry_and_its_function_loads():
    assert set(EXPERIMENTS) == set(REGISTRY)
    assert all(callable(experiment.load()) for experiment in REGISTRY.values())


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_config_composes(name):
    cfg = composed(name)
    assert cfg.experiment == name
    assert isinstance(cfg.seed, int) and cfg.n_seeds >= (30 if name == "dqn" else 100)
    assert OmegaConf.get_type(cfg.options) is schema.OPTIONS[name]  # the options the registry names
    build_node(cfg)


def test_cli_runs_fig3_in_a_temporary_directory(tmp_path, main_in_process):
    proc = main_in_process("+exp=fig3", "n_seeds=4", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "data/results/fig3-n_seeds=4"  # not the experiment's own 1000 seeds: a folder of its own
    table = pd.read_csv(folder / "consumption.csv")
    assert len(table) == 4 * 5 * 3  # seeds x rewards x activities
    assert (folder / "fig3.png").stat().st_size > 10_000 and not (tmp_path / "paper").exists()
    assert (folder / "metadata.json").exists()


def test_a_students_reward_file_runs_from_the_command_line(tmp_path, main_in_process):
    (tmp_path / "my_reward.py").write_text(
        "import numpy as np\n\ndef r8(perf, battery_after, fm_norm):\n    return np.cos(perf - fm_norm) * battery_after\n"
    )
    proc = main_in_process("+exp=fig3", "n_seeds=3", "node.days=1", "rewards=[R1,my_reward.py:r8]", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_csv(
        tmp_path / "data/results/fig3-R1-r8__n_seeds=3__node.days=1.0/summary.csv"
    )  # a student's run: its own folder
    assert set(table["reward"]) == {"R1", "r8"}


@pytest.mark.parametrize(
    "args, key",
    [
        (["+exp=fig3", "seed=abc"], "seed"),
        (["+exp=fig3", "n_seeds=-3"], "n_seeds"),
        (["+exp=fig3", "rewards=[R1,nofile.py:r8]"], "rewards"),
    ],
)
def test_bad_input_on_the_command_line_exits_cleanly(tmp_path, main_in_process, args, key):
    proc = main_in_process(*args, cwd=tmp_path)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert key in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_unknown_experiment_lists_the_known_ones(tmp_path, main_in_process):
    proc = main_in_process("+exp=fig99", cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "fig3" in proc.stderr and "table5" in proc.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "exp, overrides, key",
    [
        ("fig3", ["n_seeds=0"], "n_seeds"),
        ("fig3", ["seed=1.5"], "seed"),
        ("fig3", ["node.capacity_mah=-100"], "node.capacity_mah"),
        ("fig3", ["reward_params.beta=1.5"], "reward_params.beta"),
        ("fig3", ["reward_params.delta_b_reading=bogus"], "reward_params.delta_b_reading"),
        ("fig3", ["rewards=[R1,R9]"], "rewards"),
        ("fig3", ["agent.gamma=2"], "agent.gamma"),
        ("fig3", ["+options.nonsense=1"], "options"),
        ("fig3", ["fix_environment=maybe"], "fix_environment"),
        ("fig4", ["node.capacity_ah=0"], "node.capacity_ah"),
        ("fig4", ["node.days=400"], "node.days"),
        ("fig4", ["node.start_date=2021-02-30"], "node.start_date"),
        ("fig4", ["node.mounting=on_a_stick"], "node.mounting"),
        ("fig4", ["node.latitude_deg=95"], "node.latitude_deg"),
        ("fig4", ["reward_params.rho=[1,0.3,0.6,0]"], "reward_params.rho"),
        ("fig4", ["rewards=[R6,R7]"], "rewards"),
    ],
)
def test_bad_config_values_name_the_key_and_write_nothing(tmp_path, monkeypatch, exp, overrides, key):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as err:  # wrong types and unknown keys already when composing
        run(compose_exp(exp, *overrides))
    assert str(err.value).startswith(key)
    assert list(Path(tmp_path).iterdir()) == []


def test_cli_runs_a_buoy_figure_and_its_own_configuration_writes_the_replications_folders(tmp_path, main_in_process):
    proc = main_in_process("+exp=fig7", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "paper/figures/fig7.png").exists()
    per_seed = pd.read_csv(tmp_path / "data/results/fig7/per_seed.csv")
    assert len(per_seed) == 200 and set(per_seed["reward"]) == {"R7"}
    assert list((tmp_path / "data/cache/solar").glob("*.npz"))


def test_a_reward_returning_nan_stops_the_run_before_writing(tmp_path, monkeypatch):
    (tmp_path / "bad.py").write_text("def nan_reward(perf):\n    return perf * float('nan')\n")
    monkeypatch.chdir(tmp_path)
    cfg = compose_exp("fig3", "n_seeds=2", "rewards=[bad.py:nan_reward]")
    with pytest.raises(RewardError, match="non-finite"):
        run(cfg)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["__pycache__", "bad.py"] or sorted(
        p.name for p in tmp_path.iterdir()
    ) == ["bad.py"]


def test_a_reward_of_the_wrong_shape_stops_the_run(tmp_path, monkeypatch):
    (tmp_path / "bad.py").write_text("def short(perf):\n    return perf[:1]\n")
    monkeypatch.chdir(tmp_path)
    cfg = compose_exp("fig3", "n_seeds=2", "rewards=[bad.py:short]")
    with pytest.raises(RewardError, match="shape"):
        run(cfg)
    assert not (tmp_path / "data").exists()


def test_body_sensitivity_records_a_status_for_every_claim_and_variation():
    from replicate.agent import QLearning
    from replicate.claims import CLAIMS
    from replicate.experiments.body import run_body_sensitivity
    from replicate.experiments.spec import BodySensitivityOptions, RunSpec
    from replicate.models.body_node import BodyNode

    result = run_body_sensitivity(
        RunSpec(BodyNode(days=1), QLearning(), ["R1", "R2", "R3", "R4", "R5"], {"beta": 0.3}, seed=0, n_seeds=10),
        BodySensitivityOptions(variations=[["agent", "gamma", [0.5]], ["node", "voltage_v", [3.0]]]),
    )
    table = result.tables["sensitivity"]
    body_claims = {c.id for c in CLAIMS if set(c.experiments) <= {"fig3", "table5"}}
    assert set(table["claim"]) == body_claims
    assert set(table["variation"]) == {"default", "gamma=0.5", "voltage_v=3.0"}
    from replicate.claims import STATUSES

    assert table["status"].isin(STATUSES).all()


def test_the_committed_report_matches_the_committed_results():
    """The report's generated blocks cannot drift from data/results: regenerating them from the
    committed results must change nothing (rerun python -m replicate.all after a model change)."""
    from replicate import report
    from replicate.claims import load_results

    root = Path(__file__).resolve().parents[1]
    text = (root / "paper/README.md").read_text()
    results = load_results(root / "data/results")
    assert report.fill(text, report.blocks(results, root / "data/results")) == text


def test_the_abstract_is_generated_from_the_numbers_it_states():
    """Every number and status of the abstract is read from the results (none is typed in the
    function that writes it, save the CIs' 95 % and the names Figures 4-8, Table 5, R1-R7), and
    moves with them."""
    import ast
    import inspect
    import re

    from replicate import report
    from replicate.analysis.buoy import uninformative_definitions
    from replicate.claims import evaluate, load_results

    typed = [
        node.value
        for node in ast.walk(ast.parse(inspect.getsource(report.abstract_block)))
        if isinstance(node, ast.Constant) and isinstance(node.value, str)
    ]
    assert set(re.findall(r"(?<![\w.])(?<!Table )\d+(?:\.\d+)?", " ".join(typed))) <= {"95", "4", "8"}

    results = load_results(Path(__file__).resolve().parents[1] / "data/results")
    evaluated = evaluate(results)
    text = report.abstract_block(results, evaluated)
    status = {c.id: m.status for c, m in evaluated if m is not None}
    assert f"judged each of its {len(status)} claims" in text
    assert f"{list(status.values()).count('replicated')} replicated" in text
    assert f"over {results['fig3']['consumption']['run'].nunique()} independent runs on the body node and " in text
    rho = [results[f"fig{i}"]["per_seed"]["fs_battery_spearman"].mean() for i in range(4, 9)]
    assert f"rho(B, Fs) {min(rho):.2f} to {max(rho):.2f}" in text
    left_out = uninformative_definitions(results["learning_time"]["definitions"])
    assert f"under {8 - len(left_out)} informative definitions" in text and f"({len(left_out)} more hold" in text
    for row in results["learning_time"]["median_reduction"].itertuples():
        assert f"{row.text} with {row.capacity_ah:g} Ah" in text
    evidence = next(m.evidence for c, m in evaluated if c.id == "conclusion.r6_r7_better_than_r1_r2")
    won, total, lost = re.search(r"(\d+) of (\d+) comparisons won, (\d+) lost", evidence).groups()
    assert f"win {won} of {total} comparisons and lose {lost} ({status['conclusion.r6_r7_better_than_r1_r2']})" in text
    assert f"(R1 {status['fig3.r1_adapts']}, R2 {status['fig3.r2_adapts']})" in text
    # the numbers move with the results, and a missing experiment leaves a line that says so
    half = {**results, "fig4": {**results["fig4"], "per_seed": results["fig4"]["per_seed"].iloc[:50]}}
    assert "the body node and 50 on the buoy" in report.abstract_block(half, evaluated)
    assert report.abstract_block({}, evaluated).startswith("(run `python -m replicate.all`")


def test_report_without_results_exits_cleanly(tmp_path):
    from replicate import report

    assert report.main([str(tmp_path / "README.md"), str(tmp_path / "results")]) == 2


def test_cli_runs_from_a_folder_that_holds_the_report(tmp_path, main_in_process):
    """From the repository root (where paper/README.md exists) a single run works."""
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper/README.md").write_text("report\n")
    proc = main_in_process("+exp=fig3", "n_seeds=2", "node.days=1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize(
    "args, key",
    [
        (["+exp=fig3", "node.fm_walk_hz=[1.9]"], "node.fm_walk_hz"),
        (["+exp=fig3", "node.fm_thresholds_hz=[1,2,3]"], "node.fm_thresholds_hz"),
        (["+exp=fig3", "rewards=R1"], None),
        (["+exp=fig3", "reward_params=null"], None),
        (["+exp=table5", "options.beta_sweep=0.5"], "options.beta_sweep"),
        (["+exp=table5", "options.beta_sweep=[0.5,0.5]"], "options.beta_sweep"),
        (["+exp=learning_time", "options.capacities_ah=5.2"], "options.capacities_ah"),
        (["+exp=learning_time", "rewards=[R7]"], "rewards"),
        (["+exp=fig3", "rewards=[R6]"], "rewards"),
        (["+exp=fig4", "node.frequencies_per_h=[1,2,3,4,5,6,7,8,9,10,11,12,13]"], "node.frequencies_per_h"),
        (["+exp=fig3", "node.harvest_power_uw=[a,b,c]"], "node.harvest_power_uw"),
    ],
)
def test_more_bad_input_gives_one_line_and_no_traceback(tmp_path, main_in_process, args, key):
    proc = main_in_process(*args, "n_seeds=2", "node.days=1", cwd=tmp_path)
    assert "Traceback" not in proc.stderr, proc.stderr
    if key is None:  # accepted: a lone reward name, or no reward parameters
        assert proc.returncode == 0, proc.stderr
    else:
        assert proc.returncode == 2 and key in proc.stderr, proc.stderr
        assert not (tmp_path / "data/results").exists()


# --- typed configs: every Hydra-level mistake is one line and exit code 2 ------------------------
def run_main(argv, capsys):
    """``python -m replicate ARGV`` in this process: (exit code, stdout, stderr lines)."""
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    out, err = capsys.readouterr()
    return exit_.value.code, out, err.splitlines()


@pytest.mark.parametrize(
    "args, says",
    [
        (["+exp=fig3", "+n_seed=5"], "n_seed: unknown key; did you mean n_seeds?"),
        (["+exp=fig3", "n_seed=5"], "n_seed: unknown key; did you mean n_seeds?"),
        (["+exp=fig3", "+reward_params.bta=0.9"], "reward_params.bta: no reward of this run takes it"),
        (["+exp=nope"], "exp='nope' is invalid: allowed one of body_sensitivity, buoy_rewards, diagnose, dqn, fig3"),
        (["+exp=fig3", "agent=nope"], "agent='nope' is invalid: allowed one of qlearning"),
        (["+exp=fig3", "+exp=fig4"], "exp='fig4' is invalid: allowed one exp per run"),
        (["+exp=fig3", "node.capacity_mha=50"], "node.capacity_mha: unknown key; did you mean node.capacity_mah?"),
        (["+exp=fig3", "+options.nonsense=1"], "options.nonsense: unknown key; this experiment takes no options"),
        (
            ["+exp=table5", "+options.beta_swep=[0.5]"],
            "options.beta_swep: unknown key; did you mean options.beta_sweep?",
        ),
        (["+exp=dqn", "options.dqn.learning_rat=0.1"], "did you mean options.dqn.learning_rate?"),
        (["+exp=fig3", "node=boat"], "node='boat' is invalid: allowed one of body, buoy"),
        (["+exp=fig3", "seed=abc"], "seed='abc' is invalid: allowed an integer"),
        (["+exp=fig3", "node.days=long"], "node.days='long' is invalid: allowed a number"),
        (["+exp=fig4", "node.days=2.5"], "node.days='2.5' is invalid: allowed an integer"),
        (["+exp=table5", "options.beta_sweep=[a]"], "options.beta_sweep='[a]' is invalid: allowed a list of numbers"),
        (["+exp=fig3", "n_seeds=[1"], "override='n_seeds=[1' is invalid"),
        (["-m", "+exp=fig3", "seed=x,y"], "seed='x' is invalid: allowed an integer"),  # every point bad
        (["+exp=fig3", "+n_seed=5", "--cfg", "job"], "n_seed: unknown key"),
        # the confusing cases: each line names the likely fix
        (["exp=fig3"], "exp='fig3' is invalid: allowed +exp=fig3 (a leading +"),
        (["+exp=fig3", "days=0"], "days: unknown key; did you mean node.days?"),
        (["+exp=fig3", "rewards=R1,R5"], "rewards='R1,R5' is invalid: allowed a list rewards=[R1,R5], or one job each"),
        (["+exp=fig3", "reward_params.bta=0.9"], "did you mean reward_params.beta? (keys of reward_params: beta"),
        (["+exp=fig3", "reward_params.steep=2"], "a new key is added with a +: +reward_params.steep=2"),
        (["+exp=diagnose", "rewards=[R6,R7]"], "R6 is for the buoy node (node=buoy)"),
        (["+exp=fig3", "--cfg", "job", "+n_seed=5"], "unrecognized arguments: +n_seed=5"),
    ],
)
def test_a_hydra_level_mistake_is_one_line_naming_the_key_and_what_is_allowed(
    tmp_path, monkeypatch, capsys, args, says
):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_main(args, capsys)
    assert code == 2
    assert len(err) == 1 and says in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_the_typo_cases_fail_the_same_through_a_real_command_line(tmp_path):
    for args, says in (
        (["+exp=fig3", "+n_seed=5"], "did you mean n_seeds?"),
        (["+exp=fig3", "+reward_params.bta=0.9"], "R1 takes beta, delta_b_reading"),
        (["+exp=nope"], "table5"),
    ):
        proc = python_m("replicate", *args, cwd=tmp_path)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and says in proc.stderr, proc.stderr
        assert list(tmp_path.iterdir()) == []


def test_a_misspelt_function_name_suggests_the_closest(tmp_path, monkeypatch, capsys):
    (tmp_path / "mine.py").write_text("def r_good(perf):\n    return perf\n")
    monkeypatch.chdir(tmp_path)
    code, _, err = run_main(["+exp=fig3", "rewards=[mine.py:r_god]"], capsys)
    assert code == 2 and len(err) == 1 and err[0].endswith("has no function 'r_god' (did you mean mine.py:r_good?)")
    assert [p.name for p in tmp_path.iterdir()] == ["mine.py"]


def test_the_unknown_reward_parameter_names_each_rewards_parameters(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as err:
        run(compose_exp("fig3", "+reward_params.bta=0.9"))
    assert str(err.value) == (
        "reward_params.bta: no reward of this run takes it (did you mean beta?); R1 takes "
        "beta, delta_b_reading; R2 takes beta; R3 takes delta_b_reading; R4 takes none; "
        "R5 takes r5_reading, delta_b_reading"
    )


def test_default_reward_params_are_never_refused_and_a_changed_one_must_be_taken():
    from replicate.analysis.arms import expand_zoo

    for name in EXPERIMENTS:  # every run carries the paper's beta, readings and rho by default
        cfg = composed(name)
        rewards = expand_zoo(list(cfg.rewards), "buoy" if "buoy" in cfg.node._target_ else "body")
        validation.check_reward_params(rewards, dict(cfg.reward_params))
    validation.check_reward_params(["R6"], {"beta": 0.3, "rho": [1, 0.6, 0.3, 0]})  # defaults, even unused
    with pytest.raises(ConfigError, match="reward_params.beta: no reward of this run takes it; R6 takes rho"):
        validation.check_reward_params(["R6"], {"beta": 0.5})


def test_a_students_reward_parameter_is_accepted_when_the_reward_takes_it(tmp_path, monkeypatch):
    (tmp_path / "mine.py").write_text(
        "def r8(perf, battery_after, my_weight=0.5):\n"
        "    return my_weight * perf + (1 - my_weight) * battery_after\n"
        "def open_reward(perf, **params):\n    return perf\n"
    )
    monkeypatch.chdir(tmp_path)
    validation.check_reward_params(["R1", "mine.py:r8"], {"my_weight": 0.2})
    validation.check_reward_params(["mine.py:open_reward"], {"anything": 1})  # **params takes every key
    with pytest.raises(ConfigError, match="r8 takes my_weight"):
        validation.check_reward_params(["mine.py:r8"], {"my_wieght": 0.2})


def test_cfg_job_help_and_a_multirun_still_work(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    cli.main(["+exp=fig4", "node.days=3", "--cfg", "job"])
    printed = capsys.readouterr().out
    assert "capacity_ah: 5.2" in printed and "days: 3" in printed and "tolerance: 0.1" in printed
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0 and "exp: body_sensitivity" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []


def test_the_node_and_agent_classes_are_the_schemas():
    from replicate.agent import QLearning
    from replicate.models.body_node import BodyNode
    from replicate.models.buoy import Buoy

    cfg = composed("fig4")
    assert issubclass(OmegaConf.get_type(cfg.node), Buoy) and OmegaConf.get_type(cfg.agent) is QLearning
    assert OmegaConf.get_type(cfg.options) is schema.OPTIONS["fig4"]
    assert OmegaConf.get_type(composed("fig3").node) is schema.BodyNodeConfig
    assert build_node(composed("fig3")) == BodyNode()
    for cls in (BodyNode, Buoy, QLearning):
        OmegaConf.structured(cls)  # battery is a property, not a field


def test_every_parameter_has_a_unit_slot_and_a_primary_source_written_once():
    from replicate.params import parameters

    for part, cls, skip in schema.REPORT_PARTS:
        for p in parameters(cls):
            if p.name in skip:
                continue
            assert p.doc and p.source, (part, p.name)
            assert "facts sheet" not in p.source and "modeling-facts" not in p.source, (part, p.name)
    assert "assumption" in {p.name: p.source for p in parameters(schema.Buoy)}["beacon_w"]


def test_the_report_parameter_table_comes_from_the_schemas(tmp_path):
    from replicate import report
    from replicate.models.body_node import BodyNode

    block = report.blocks({}, tmp_path)["parameters"]
    assert block == schema.parameter_table()
    assert "| body node | `capacity_mah` | `100.0` | mAh |" in block
    assert block.count("\n") + 1 == 2 + sum(len(parameters_of(cls, skip)) for _, cls, skip in schema.REPORT_PARTS)
    assert len(parameters_of(BodyNode, ())) == 16


def parameters_of(cls, skip):
    from replicate.params import parameters

    return [p for p in parameters(cls) if p.name not in skip]


def test_the_committed_config_reference_is_what_the_schemas_generate():
    """docs/config.md is generated: rerun python -m replicate.schema docs/config.md after a change."""

    root = Path(__file__).resolve().parents[1]
    assert (root / "docs/config.md").read_text() == schema.config_reference()


def test_python_m_replicate_all_refuses_a_typo_before_running_anything(tmp_path, monkeypatch, capsys):
    from replicate.experiments import EXPERIMENTS

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(EXPERIMENTS["dqn"], "available", lambda: False)  # as without the [rl] extra
    with pytest.raises(SystemExit) as exit_:
        main_job.main_all(["+n_seed=5"])
    out, err = capsys.readouterr()
    assert exit_.value.code == 2 and len(err.splitlines()) == 1 and "did you mean n_seeds?" in err
    assert out == "", "the mistake is the first line printed, before 'dqn: skipped ...'"
    assert list(tmp_path.iterdir()) == []


def test_python_m_replicate_all_help_prints_its_usage(capsys):
    with pytest.raises(SystemExit) as exit_:
        main_job.main_all(["--help"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("usage: python -m replicate.all [--jobs N]")


def test_run_is_compose_validate_resume_check_run_write(tmp_path, monkeypatch):
    """The steps of run, callable one by one (notebooks call run(compose_experiment(...)))."""
    from replicate import outputs
    from replicate.experiments.spec import NoOptions

    monkeypatch.chdir(tmp_path)
    job = validate(compose_experiment("fig3", ["n_seeds=2", "node.days=1", "rewards=[R1,R3]"]))
    assert (
        job.name == "fig3"
        and job.spec.node.days == 1
        and job.spec.rewards == ["R1", "R3"]
        and job.options == NoOptions()
    )
    environment = outputs.environment_metadata()
    assert not already_done(job, environment)
    result, elapsed = execute(job)
    written = write(job, result, elapsed, environment)
    assert (tmp_path / "data/results/fig3-R1-R3__n_seeds=2__node.days=1.0/consumption.csv").exists() and written
    assert is_complete(job.results_dir, job.comparable, environment)


@pytest.mark.parametrize("args", [["--jobs", "0"], ["--jobs=two"], ["--jobs"]])
def test_python_m_replicate_all_refuses_a_bad_number_of_jobs_in_one_line(tmp_path, monkeypatch, capsys, args):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main_job.main_all(args)
    err = capsys.readouterr().err.splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and err[0].startswith("error: --jobs=")
    assert list(tmp_path.iterdir()) == []


def run_parallel(names, overrides, jobs=2, extra=None):
    """The main job's parallel part: its pool, the configs composed here (with ``extra[name]``
    overrides for some), the experiments in the workers."""
    extra = extra or {}
    pool = main_job.start_pool(jobs)
    try:
        configs = {name: compose_experiment(name, [*overrides, *extra.get(name, [])]) for name in names}
        main_job.run_parallel(pool, names, configs, jobs)
        pool.shutdown(wait=True)
    finally:
        main_job.stop_pool(pool)


@pytest.mark.schedule_first(15)
def test_the_main_jobs_workers_write_the_same_tables_as_one_process(tmp_path, monkeypatch):
    """python -m replicate.all runs its experiments in worker processes: each is seeded on its
    own, so the tables are byte-identical to those of the experiments run one after another;
    body_sensitivity's cases are shared among the workers and its table is the same too."""
    monkeypatch.chdir(tmp_path)
    small = ["n_seeds=3", "node.days=1"]
    five_cases = "options.variations=[[reward_params,beta,[0.1]],[agent,gamma,[0.0,0.5]],[node,voltage_v,[3.0]]]"
    run_parallel(
        ["fig4", "body_sensitivity", "fig3"],
        [*small, "paths.results=parallel", "paths.figures=parallel/figures"],
        extra={"body_sensitivity": [five_cases]},
    )
    for name in ("fig3", "fig4", "body_sensitivity"):
        cases = [five_cases] if name == "body_sensitivity" else []
        run(compose_experiment(name, [*small, *cases, "paths.results=serial", "paths.figures=serial/figures"]))
    tables = sorted(p.relative_to(tmp_path / "serial") for p in (tmp_path / "serial").rglob("*.csv"))
    assert len(tables) >= 6
    for table in tables:
        assert (tmp_path / "parallel" / table).read_bytes() == (tmp_path / "serial" / table).read_bytes(), table


def test_a_mistake_found_inside_a_worker_stops_the_main_job_with_one_line(tmp_path, monkeypatch, capsys):
    """A student's reward is checked when its run starts, in the worker: the parent prints its
    one line, stops the other workers and exits with 2."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.py").write_text("import numpy as np\n\ndef r8(perf):\n    return np.full_like(perf, np.nan)\n")
    with pytest.raises(SystemExit) as exit_:
        run_parallel(["fig3", "table5"], ["n_seeds=3", "node.days=1", "rewards=[R1,bad.py:r8]"])
    err = capsys.readouterr().err.splitlines()
    assert exit_.value.code == 2 and len(err) == 1 and "r8" in err[0] and err[0].startswith("error: fig3:")
    assert not (tmp_path / "data/results").exists() or not any((tmp_path / "data/results").rglob("*.csv"))


# --- Ctrl-C and SIGTERM: one line, exit 130 or 143, nothing half written ------------------------
MARKS_COMPUTING = """import traceback
from pathlib import Path


def r8(perf, battery_after):
    if any(f.name == "execute" for f in traceback.extract_stack()):  # replicate.run.execute: it computes
        Path("computing").touch()
    return perf * battery_after
"""


def shm_entries() -> dict:
    """``{"<pid>_<name>": path}`` of loky's and joblib's entries in /dev/shm (named with their pid)."""
    import re

    shm = Path("/dev/shm")
    found = (re.search(r"(?:loky-|memmapping_folder_)(\d+)", p.name) for p in (shm.iterdir() if shm.is_dir() else []))
    return {f"{m[1]}_{m.string}": m.string for m in found if m}


def pid_alive(pid: int) -> bool:
    return Path(f"/proc/{pid}").exists()


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize(
    "how, launch",
    [
        ("INT", []),
        ("TERM", ["-m", "seed=0,1"]),
        ("INT", ["-m", "seed=0,1", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]),
    ],
)
def test_ctrl_c_or_sigterm_while_computing_is_one_line_and_leaves_nothing_half_written(tmp_path, how, launch):
    """A run or a sweep (basic and joblib launchers) stopped while it computes prints one line,
    exits 130 (SIGINT) or 143 (SIGTERM), and leaves no partial result, no empty job folder and
    nothing of its own in /dev/shm."""
    import signal
    import time

    if "hydra/launcher=joblib" in launch:
        pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    (tmp_path / "mine.py").write_text(MARKS_COMPUTING)
    shm_before = set(shm_entries())
    proc = Forked(
        "replicate",
        *launch,
        "+exp=fig3",
        "rewards=[mine.py:r8]",
        "n_seeds=20",
        cwd=tmp_path,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as a terminal's Ctrl-C
    )
    for _ in range(3000):
        if (tmp_path / "computing").exists() or proc.poll() is not None:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it computed"
    proc.send_signal(getattr(signal, f"SIG{how}"))
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == (130 if how == "INT" else 143), err
    said = "interrupted: the run was stopped" if how == "INT" else "stopped (SIGTERM): the run was stopped"
    assert err.startswith(said) and len(err.splitlines()) == 1, err
    left = [p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_dir() or p.suffix == ".tmp"]
    # no result, no empty job folder (the sweep's own folder may keep Hydra's multirun.yaml)
    assert (left if not launch else [p for p in left if p.count("/") >= 4]) == [], left
    # loky's semaphores and joblib's memmapping folders carry the pid of the process that made them:
    # a new one whose process is gone was left behind
    assert not [name for name in set(shm_entries()) - shm_before if not pid_alive(int(name.split("_")[0]))]
