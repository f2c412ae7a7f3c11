"""Config validation: every error names its YAML path."""

from pathlib import Path

import pytest
import yaml

from trms_id.config import load_config, parse_config
from trms_id.errors import ConfigError


def _write(tmp_path: Path, cfg: dict, name: str = "fit.yaml") -> Path:
    (tmp_path / "d.csv").write_text("t,u,q\n0,0,0\n0.1,0,0\n")
    p = tmp_path / name
    p.write_text(yaml.safe_dump(cfg))
    return p


BASE = {"model": "trms.newton", "data": {"train": ["d.csv"]}}


def test_minimal_config_resolves_paths_from_config_folder(tmp_path, monkeypatch):
    monkeypatch.chdir("/")  # the working directory must not matter
    cfg = load_config(_write(tmp_path, BASE))
    assert cfg.data.train[0].path == (tmp_path / "d.csv").resolve()
    assert cfg.model.name == "trms.newton" and cfg.estimation.method == "multiple_shooting"


@pytest.mark.parametrize(
    "patch, message",
    [
        ({"modle": "x"}, r"config.modle: unknown key \(did you mean model\? allowed"),
        ({"estimation": {"shooting_intervall": 5}}, r"estimation.shooting_intervall: unknown key \(did you mean "
                                                    r"shooting_interval\?"),
        ({"discovery": {"alpah": 0.01}}, r"discovery.alpah: unknown discovery option \(did you mean alpha\?"),
        ({"xyzzy": 1}, r"config.xyzzy: unknown key \(allowed"),
        ({"estimation": {"shooting_interval": 0}}, r"estimation.shooting_interval: must be >= 1"),
        ({"estimation": {"method": "collocation"}}, r"estimation.method: 'collocation' is not one of"),
        ({"estimation": {"integrator": {"method": "euler"}}}, r"estimation.integrator.method: 'euler'"),
        ({"estimation": {"initial_states": {"alpha_v": "guess"}}}, r"estimation.initial_states.alpha_v"),
        ({"estimation": {"tol": -1}}, r"estimation.tol: must be positive"),
        ({"parameters": {"k": {"lower": 1.0, "upper": 0.5}}}, r"parameters.k: lower \(1\) must be < upper"),
        ({"parameters": {"k": {"valu": 1.0}}}, r"parameters.k.valu: unknown key"),
        ({"parameters": {"k": {"value": "big"}}}, r"parameters.k.value: expected a number"),
        ({"data": {"train": ["missing.csv"]}}, r"data.train\[0\].file: .*missing.csv does not exist"),
        ({"data": {"train": []}}, r"data.train: at least one"),
        ({"data": {"train": [{"file": "d.csv", "window": [5, 1]}]}}, r"data.train\[0\].window: start"),
        ({"data": {"train": [{"file": "d.csv", "columns": {"u": {"column": "u", "unit": "furlong"}}}]}},
         r"data.train\[0\].columns.u.unit: unknown unit 'furlong'"),
        ({"model": {"name": "trms.newton", "file": "x.py"}}, r"model: give exactly one of"),
        ({"report": {"plot": True}}, r"report.plot: unknown key"),
        # issue 15: limits of the solver and of file names, fields given twice
        ({"estimation": {"max_iter": 2 ** 31}}, r"estimation.max_iter: must be <= 2147483647"),
        ({"estimation": {"shooting_interval": 2 ** 40}}, r"estimation.shooting_interval: must be <= 2147483647"),
        ({"estimation": {"noise_sigma": {"q": 1e200}}}, r"estimation.noise_sigma.q: 1e\+200 is too large"),
        ({"name": "../../x"}, r"name: '../../x' is used as a file or folder name"),
        ({"name": "a b"}, r"name: 'a b' .* e.g. 'a_b'"),
        ({"description": ["x"]}, r"description: expected text"),
        ({"data": {"train": [{"file": "d.csv", "name": "x/y"}]}}, r"data.train\[0\].name: 'x/y'"),
        ({"data": {"train": ["d.csv"], "outputs": ["q", "q"]}}, r"data.outputs\[1\]: 'q' is listed twice"),
    ],
)
def test_config_errors_name_the_path(tmp_path, patch, message):
    cfg = {**BASE, **patch}
    with pytest.raises(ConfigError, match=message):
        load_config(_write(tmp_path, cfg))


def test_not_yaml_and_empty(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("model: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)
    p.write_text("")
    with pytest.raises(ConfigError, match="empty"):
        load_config(p)
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="expected a mapping"):
        parse_config([1, 2])


def test_yaml_exponent_without_sign_is_a_number(tmp_path):
    # PyYAML (YAML 1.1) reads 1.0e4 as a string; the config treats it as the number it is.
    cfg = load_config(_write(tmp_path, {**BASE, "parameters": {"k": {"value": "1.0e4", "upper": "1e5"}},
                                         "estimation": {"init_nodes": "simulation"}}))
    assert cfg.parameters["k"].value == 1.0e4 and cfg.parameters["k"].upper == 1e5
    assert cfg.estimation.init_nodes == "simulation"
    with pytest.raises(ConfigError, match="estimation.init_nodes"):
        load_config(_write(tmp_path, {**BASE, "estimation": {"init_nodes": "guess"}}))


def test_duplicate_keys_and_alias_expansion_are_refused(tmp_path):
    p = tmp_path / "fit.yaml"
    (tmp_path / "d.csv").write_text("t,u,q\n0,0,0\n0.1,0,0\n")
    p.write_text("model: trms.newton\ndata: {train: [d.csv]}\nestimation:\n  tol: 1e-6\n  tol: 1e-9\n")
    with pytest.raises(ConfigError, match=r"estimation.tol: key given twice in one mapping \(lines 4 and 5\)"):
        load_config(p)
    p.write_text("model: trms.newton\ndata: {train: [d.csv]}\ndescription: &a [*a]\n")
    with pytest.raises(ConfigError, match=r"description\[0\]: a YAML alias refers"):
        load_config(p)
    p.write_text("model: trms.newton\ndata: {train: [d.csv]}\nname: good_name-1.0\n")
    assert load_config(p).name == "good_name-1.0"
