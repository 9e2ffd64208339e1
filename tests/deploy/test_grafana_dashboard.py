"""deploy/grafana: the dashboard is well-formed Grafana JSON whose panels cover what
operators watch, and every query in it (and in the alert rules) names metrics the
server declares and runs on a real Prometheus scraping the real server; queries over
series the traffic produced return data."""

from __future__ import annotations

import json
import re

import pytest
import yaml

from conftest import DEPLOY, REPO

DASHBOARD = DEPLOY / "grafana" / "dashboards" / "t2reward.json"
RULES = DEPLOY / "prometheus" / "rules" / "t2reward.yml"
METRIC = re.compile(r"\bt2reward_[a-z0-9_]+")
HISTOGRAM_SERIES = ("_bucket", "_count", "_sum")


def dashboard() -> dict:
    return json.loads(DASHBOARD.read_text())


def panels() -> list[dict]:
    return [p for p in dashboard()["panels"] if p["type"] != "row"]


def expressions() -> list[tuple[str, str]]:
    return [(panel["title"], target["expr"]) for panel in panels() for target in panel["targets"]]


def alert_expressions() -> list[tuple[str, str]]:
    groups = yaml.safe_load(RULES.read_text())["groups"]
    return [(rule["alert"], rule["expr"]) for group in groups for rule in group["rules"]]


def concrete(expr: str) -> str:
    """``expr`` as Grafana sends it for job t2reward, all instances."""
    return expr.replace("$__rate_interval", "1m").replace("$job", "t2reward").replace("$instance", ".*")


def base_name(series: str) -> str:
    for suffix in HISTOGRAM_SERIES:
        if series.endswith(suffix) and series.removesuffix(suffix).endswith("_seconds"):
            return series.removesuffix(suffix)
    return series


def declared_metrics() -> set[str]:
    names = set()
    for source in (REPO / "crates").glob("*/src/**/*.rs"):
        names |= set(re.findall(r'"(t2reward_[a-z0-9_]+)"', source.read_text()))
    return names


def test_the_dashboard_is_well_formed():
    board = dashboard()
    assert board["uid"] and board["title"] and board["schemaVersion"] >= 36
    ids = [p["id"] for p in board["panels"]]
    assert len(ids) == len(set(ids))
    cells = set()
    for panel in board["panels"]:
        grid = panel["gridPos"]
        assert grid["x"] >= 0 and grid["x"] + grid["w"] <= 24, panel["title"]
        for x in range(grid["x"], grid["x"] + grid["w"]):
            for y in range(grid["y"], grid["y"] + grid["h"]):
                assert (x, y) not in cells, f"{panel['title']} overlaps another panel"
                cells.add((x, y))
    variables = {v["name"]: v for v in board["templating"]["list"]}
    assert variables["datasource"]["type"] == "datasource" and variables["datasource"]["query"] == "prometheus"
    for panel in panels():
        assert panel["datasource"] == {"type": "prometheus", "uid": "${datasource}"}, panel["title"]
        refs = [t["refId"] for t in panel["targets"]]
        assert refs and len(refs) == len(set(refs)), panel["title"]
        assert all(t["expr"].strip() for t in panel["targets"]), panel["title"]
        # Every query honours the job and instance pickers.
        for target in panel["targets"]:
            for selector in re.findall(r"t2reward_[a-z0-9_]+\{([^}]*)\}", target["expr"]):
                assert 'job="$job"' in selector and 'instance=~"$instance"' in selector, target["expr"]


@pytest.mark.parametrize(
    "needed",
    [
        r"rate\(t2reward_frames_total",
        r"histogram_quantile\(0\.5, sum by \(le\) \(rate\(t2reward_frame_duration_seconds_bucket",
        r"histogram_quantile\(0\.99, sum by \(le\) \(rate\(t2reward_frame_duration_seconds_bucket",
        r"histogram_quantile\(0\.99, sum by \(le, path\) \(rate\(t2reward_frame_seconds_bucket",
        r"sum by \(stage, outcome\) \(rate\(t2reward_vlm_queries_total",
        r"t2reward_setup_duration_seconds_bucket",
        r"t2reward_episodes_active",
        r"t2reward_setup_cache_hits_total.*t2reward_setup_cache_misses_total",
    ],
)
def test_the_dashboard_shows(needed):
    assert any(re.search(needed, expr) for _, expr in expressions()), needed


@pytest.mark.parametrize("where,expr", [pytest.param(w, e, id=w) for w, e in expressions() + alert_expressions()])
def test_queries_name_only_metrics_the_server_declares(where, expr):
    unknown = {base_name(name) for name in METRIC.findall(expr)} - declared_metrics()
    assert unknown == set(), f"{where}: {sorted(unknown)} not declared in crates/*/src"


@pytest.mark.parametrize("title,expr", [pytest.param(t, e, id=t) for t, e in expressions()])
def test_each_panel_query_runs_and_shows_the_traffic(monitored, title, expr):
    prometheus = monitored.prometheus
    prometheus.wait_for("sum(t2reward_frames_total)", lambda r: bool(r) and float(r[0]["value"][1]) >= 40)
    live = {r["metric"]["__name__"] for r in prometheus.query('group by (__name__) ({__name__=~"t2reward_.*"})')}
    query = concrete(expr)
    result = prometheus.query(query)  # fails on a query Prometheus rejects
    if set(METRIC.findall(expr)) <= live:
        # Every series it reads exists, so the panel must draw something (a rate
        # needs two scrapes in its window: wait for them).
        prometheus.wait_for(query, bool, within=30, what=f"{title}: {query}")
    else:
        assert isinstance(result, list)
