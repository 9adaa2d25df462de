"""The one recommender configuration: every strategy's parameters, validation, variables."""

from __future__ import annotations

import dataclasses

import pytest
from pydantic import ValidationError

from recommend import STRATEGIES, ConfigError, RecommenderConfig, build_strategy
from server.settings import Settings
from tests.recommend.cases import predictor


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_every_parameter_of_every_strategy_is_a_field(name: str) -> None:
    fields = {f.name for f in dataclasses.fields(STRATEGIES[name].params_type)}
    assert fields <= set(RecommenderConfig.model_fields)
    config = RecommenderConfig(c=0.3, noise_floor=0.05, weight=0.25, bandwidth=0.2)
    s = build_strategy(name, config, predictor() if STRATEGIES[name].needs_predictor else None)
    for f in fields:
        assert getattr(s.params, f) == getattr(config, f), f


def test_a_rooms_overrides_come_on_top_and_are_checked() -> None:
    config = RecommenderConfig(c=0.3)
    assert config.params_for("neo", {"c": 1.0}) == {"c": 1.0, "noise_floor": config.noise_floor}
    assert config.params_for("random") == {}
    with pytest.raises(ValueError, match="neo takes no parameter 'bogus'"):
        config.params_for("neo", {"bogus": 1})
    with pytest.raises(ValueError, match=r"^bad parameters for 'ucb': c must be >= 0, got -5$"):
        config.check_overrides("ucb", {"c": -5})
    with pytest.raises(ValueError, match="unknown strategy 'nope'"):
        config.params_for("nope")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"k": 0}, "k"), ({"strategy": "nope"}, "strategy"), ({"noise_floor": 0}, "noise_floor"),
     ({"weight": 2}, "weight"), ({"min_overlap": 0}, "min_overlap"), ({"bogus": 1}, "bogus")],
)  # fmt: skip
def test_bad_values_are_refused_naming_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValidationError) as exc:
        RecommenderConfig(**kwargs)
    assert exc.value.errors()[0]["loc"] == (field,)


def test_the_library_bounds_the_overlap() -> None:
    RecommenderConfig(min_overlap=10).check_library(10)
    RecommenderConfig(min_overlap=10).check_library(0)  # no library yet: nothing to compare
    with pytest.raises(ConfigError, match="11 is more than the library's 10 machines"):
        RecommenderConfig(min_overlap=11).check_library(10)


def test_settings_read_the_configuration_from_variables(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FLEETREC_RECOMMENDER__K", "7")
    monkeypatch.setenv("FLEETREC_RECOMMENDER__SCALE_ROOMS", "false")
    monkeypatch.setenv("FLEETREC_RECOMMENDER__STRATEGY", "mixture")
    r = Settings().recommender
    assert (r.k, r.scale_rooms, r.strategy) == (7, False, "mixture")
    assert r.c == RecommenderConfig().c


def test_decisions_have_their_own_reproducible_streams() -> None:
    c = RecommenderConfig(seed=3)
    assert c.decision_rng("a", 1).random() == c.decision_rng("a", 1).random()
    assert c.decision_rng("a", 1).random() != c.decision_rng("a", 2).random()
    assert c.decision_rng("a", 1).random() != c.decision_rng("b", 1).random()
    assert (
        c.decision_rng("a", 1).random() != RecommenderConfig(seed=4).decision_rng("a", 1).random()
    )


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_the_configuration_refuses_what_the_strategies_refuse(name: str) -> None:
    params_type = STRATEGIES[name].params_type
    for field in (f.name for f in dataclasses.fields(params_type)):
        for value in (-1.0, -1e-9, 0.0, 1e-9, 0.5, 1.0, 1.5, float("inf"), float("nan")):
            try:
                RecommenderConfig(**{field: value})
                config = True
            except ValidationError:
                config = False
            try:
                params_type(**{field: value})
                strategy = True
            except ValidationError:
                strategy = False
            assert config == strategy, (name, field, value)
