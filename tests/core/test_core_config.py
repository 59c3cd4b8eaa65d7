"""Config: Table 5.2 defaults, YAML + key=value merging, size presets, errors, round-trip."""

from __future__ import annotations

import pytest
import yaml

from fbperl.agents import agent_preset, config_for
from fbperl.config import Config
from fbperl.agents import resolve_config
from fbperl.errors import ConfigError, UnknownNameError

# Thesis Table 5.2 (section 5.4): rows shared by both columns ("Reference" = fb, "Ours" = FB-PERL)
SHARED_ROWS = {
    "z_dim": 50, "batch_size": 512, "lr": 1e-4, "discount": 0.98, "polyak": 0.01, "mix_ratio": 0.5,
    "ortho_coef": 1.0, "policy_noise": 0.2, "noise_clip": 0.3, "steps": 1_000_000, "z_inference_states": 10_000,
    "preprocessor_hidden_dim": 1024, "actor_hidden_dim": 1024,  # P_F and P_pi hidden dimension
}
OURS_ROWS = {
    "optimizer": "adamw", "f_arch": "transformer", "b_arch": "transformer", "f_layers": 3, "f_hidden_dim": 512,
    "b_layers": 2, "b_hidden_dim": 512, "f_heads": 4, "b_heads": 8, "expectile": 0.7, "q_heads": 1,
    "tf32": True, "autocast": "none",
}
# The Reference column's F/B sizes (F 2 x 256, B 3 x 256) contradict the thesis's own text (5.1.1:
# F heads with one hidden layer of 1024, B two hidden layers of 256) and the original FB code; the
# preset follows the text. These rows pin that reading (see the report of issue 2).
REFERENCE_ROWS = {
    "optimizer": "adam", "f_arch": "mlp", "b_arch": "mlp", "q_heads": 2,
    "f_hidden_dim": 1024, "f_layers": 1, "b_hidden_dim": 256, "b_layers": 2,
}


def value(cfg: Config, key: str):
    for section in (cfg.agent, cfg.arch, cfg.train):
        if hasattr(section, key):
            return getattr(section, key)
    raise KeyError(key)


@pytest.mark.parametrize("agent_name, rows", [
    ("fb", {**SHARED_ROWS, **REFERENCE_ROWS}),
    ("fbperl-light", {**SHARED_ROWS, **OURS_ROWS, "o_network": False, "b_reg_coef": 0.0}),
    ("fbperl-reg", {**SHARED_ROWS, **OURS_ROWS, "o_network": True, "b_reg_coef": 1.0}),
])
def test_presets_hold_table_5_2(agent_name, rows):
    cfg = resolve_config(agent_name)
    assert cfg.agent_name == agent_name and cfg.net == "thesis"
    mismatches = {k: (value(cfg, k), v) for k, v in rows.items() if value(cfg, k) != v}
    assert not mismatches, mismatches


def test_fbperl_uses_adamw_with_cosine_restarts_and_fb_uses_plain_adam():
    light, fb = resolve_config("fbperl-light"), resolve_config("fb")
    assert (light.agent.optimizer, light.agent.lr_scheduler, light.agent.weight_init) == ("adamw", "cosine_warm_restarts", True)
    assert (fb.agent.optimizer, fb.agent.lr_scheduler, fb.agent.weight_init) == ("adam", "none", False)


def write(tmp_path, text: str):
    path = tmp_path / "config.yaml"
    path.write_text(text)
    return path


def test_yaml_flat_and_nested_keys(tmp_path):
    flat = resolve_config("fbperl-light", write(tmp_path, "lr: 3.0e-4\nsteps: 1000\nf_layers: 2\n"))
    nested = resolve_config("fbperl-light", write(tmp_path, "agent:\n  lr: 3.0e-4\narch:\n  f_layers: 2\ntrain:\n  steps: 1000\n"))
    for cfg in (flat, nested):
        assert (cfg.agent.lr, cfg.train.steps, cfg.arch.f_layers) == (3e-4, 1000, 2)
    # PyYAML reads 3e-4 (no dot) as a string; it is still accepted as a number
    assert resolve_config("fbperl-light", write(tmp_path, "lr: 3e-4\n")).agent.lr == 3e-4


def test_key_value_overrides_win_over_yaml(tmp_path):
    path = write(tmp_path, "lr: 3.0e-4\nseed: 4\nagent:\n  polyak: 0.05\n")
    cfg = resolve_config("fbperl-light", path, ["lr=5e-4", "agent.polyak=0.02", "train.steps=10"])
    assert (cfg.agent.lr, cfg.agent.polyak, cfg.train.seed, cfg.train.steps) == (5e-4, 0.02, 4, 10)


@pytest.mark.parametrize("source", ["override", "yaml"])
def test_unknown_key_names_it_and_suggests_the_close_one(tmp_path, source):
    if source == "yaml":
        args = (write(tmp_path, "ortho_coeff: 2\n"), None)
    else:
        args = (None, ["ortho_coeff=2"])
    with pytest.raises(UnknownNameError) as err:
        resolve_config("fbperl-light", *args)
    assert "'ortho_coeff'" in str(err.value) and "Did you mean 'ortho_coef'" in str(err.value)


def test_unknown_key_in_a_section_and_unknown_agent():
    with pytest.raises(UnknownNameError, match="batchsize.*Did you mean 'batch_size'"):
        resolve_config("fb", overrides=["agent.batchsize=3"])
    with pytest.raises(UnknownNameError, match="Did you mean 'fbperl-reg'"):
        agent_preset("fbperl-regg")


@pytest.mark.parametrize("override, needles", [
    ("steps=abc", ["steps", "integer"]),
    ("compile=maybe", ["compile", "true or false"]),
    ("f_tokens=3", ["f_tokens", "1, 2"]),
    ("autocast=fp16", ["autocast", "none, bf16"]),
    ("device=tpu", ["device", "auto, cpu, cuda"]),
    ("lr=fast", ["lr", "number"]),
])
def test_wrong_type_names_key_and_valid_choices(override, needles):
    with pytest.raises(ConfigError) as err:
        resolve_config("fbperl-light", overrides=[override])
    assert not isinstance(err.value, UnknownNameError)
    assert all(n in str(err.value) for n in needles), str(err.value)


def test_typed_values_are_coerced():
    cfg = resolve_config("fbperl-light", overrides=["steps=1e3", "compile=true", "f_tokens=2", "batch_size=1_024"])
    assert (cfg.train.steps, cfg.train.compile, cfg.arch.f_tokens, cfg.agent.batch_size) == (1000, True, 2, 1024)


def test_malformed_override_and_missing_yaml(tmp_path):
    with pytest.raises(ConfigError, match="key=value"):
        resolve_config("fb", overrides=["lr"])
    with pytest.raises(ConfigError, match="does not exist"):
        resolve_config("fb", tmp_path / "nope.yaml")


WIDTHS = ("preprocessor_hidden_dim", "preprocessor_feature_dim", "f_hidden_dim", "b_hidden_dim",
          "actor_hidden_dim", "o_hidden_dim")


@pytest.mark.parametrize("agent_name", ["fb", "fbperl-light"])
@pytest.mark.parametrize("net, divisor", [("small", 4), ("demo", 8)])
def test_size_presets_divide_widths_and_keep_depth(agent_name, net, divisor):
    thesis, scaled = config_for(agent_name, "thesis"), resolve_config(agent_name, overrides=[f"net={net}"])
    assert scaled.net == net
    for width in WIDTHS:
        assert getattr(scaled.arch, width) == max(64, getattr(thesis.arch, width) // divisor), width  # floor: z_dim 50 -> 64
    for fixed in ("f_layers", "b_layers", "f_heads", "b_heads"):
        assert getattr(scaled.arch, fixed) == getattr(thesis.arch, fixed)
    assert scaled.agent == thesis.agent  # z_dim, batch size, ... unchanged
    with pytest.raises(UnknownNameError, match="net size preset"):
        resolve_config(agent_name, overrides=["net=tiny"])


def test_explicit_width_wins_over_size_preset_in_any_order(tmp_path):
    cfg = resolve_config("fbperl-light", write(tmp_path, "f_hidden_dim: 96\nnet: demo\n"))
    assert (cfg.arch.f_hidden_dim, cfg.arch.b_hidden_dim) == (96, 64)
    cfg = resolve_config("fbperl-light", overrides=["f_hidden_dim=96", "net=small"])
    assert (cfg.arch.f_hidden_dim, cfg.arch.b_hidden_dim) == (96, 128)


def test_b_regulariser_refuses_bf16_autocast():
    with pytest.raises(ConfigError) as err:
        resolve_config("fbperl-reg", overrides=["autocast=bf16"])
    assert "bf16" in str(err.value) and "b_reg_coef" in str(err.value)
    assert resolve_config("fbperl-reg", overrides=["autocast=bf16", "b_reg_coef=0"]).train.autocast == "bf16"
    assert resolve_config("fbperl-light", overrides=["autocast=bf16"]).train.autocast == "bf16"


@pytest.mark.parametrize("agent_name, overrides", [("fbperl-light", []), ("fbperl-reg", ["b_reg_coef=0"])])
def test_fbs_own_target_with_o_needs_the_b_regulariser(agent_name, overrides):
    with pytest.raises(ConfigError, match="in_sample_target=false keeps O only for the B regulariser"):
        resolve_config(agent_name, overrides=["in_sample_target=false", *overrides])
    assert resolve_config("fbperl-reg", overrides=["in_sample_target=false"]).agent.in_sample_target is False


@pytest.mark.parametrize("agent_name", ["fb", "fbperl-light", "fbperl-reg"])
def test_to_dict_from_dict_round_trip(agent_name):
    cfg = resolve_config(agent_name, overrides=["net=small", "lr=3e-4", "seed=7", "f_tokens=2", "compile=true"])
    assert Config.from_dict(cfg.to_dict()) == cfg
    assert Config.from_dict(yaml.safe_load(cfg.to_yaml())) == cfg  # the run directory's config.yaml
    with pytest.raises(UnknownNameError):
        Config.from_dict({**cfg.to_dict(), "optim": {}})
