"""Prometheus metrics of one app: request counts and latencies, decisions, reports."""

from __future__ import annotations

import time
from typing import Any

from fastapi import FastAPI, Response
from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Histogram,
    generate_latest,
)
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.asgi import HttpMiddleware


class Metrics:
    """The app's own registry (no process globals), and its instruments."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "fleetrec_requests",
            "HTTP requests",
            ["method", "route", "status"],
            registry=self.registry,
        )
        self.latency = Histogram(
            "fleetrec_request_seconds", "HTTP request latency", ["route"], registry=self.registry,
            buckets=(0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0),
        )  # fmt: skip
        self.decisions = Counter("fleetrec_decisions", "decisions made", registry=self.registry)
        self.reports = Counter(
            "fleetrec_reports", "reports received", ["result"], registry=self.registry
        )
        self._counted: dict[tuple[str, str, str], Any] = {}
        self._timed: dict[str, Any] = {}

    def observe(self, method: str, route: str, status: int, seconds: float) -> None:
        """Count and time one request (each label set's child looked up once, not per call)."""
        key = (method, route, str(status))
        counted = self._counted.get(key)
        if counted is None:
            counted = self._counted[key] = self.requests.labels(*key)
        timed = self._timed.get(route)
        if timed is None:
            timed = self._timed[route] = self.latency.labels(route)
        counted.inc()
        timed.observe(seconds)

    def status_counts(self) -> dict[str, int]:
        """Requests answered so far by this process, by status code."""
        out: dict[str, int] = {}
        for metric in self.requests.collect():
            for sample in metric.samples:
                if sample.name.endswith("_total"):
                    code = sample.labels["status"]
                    out[code] = out.get(code, 0) + int(sample.value)
        return dict(sorted(out.items()))

    def rejected(self) -> list[tuple[str, str, str, int]]:
        """Requests answered 4xx or 5xx by this process: (status, method, route, count)."""
        out = []
        for metric in self.requests.collect():
            for s in metric.samples:
                if s.name.endswith("_total") and s.labels["status"] >= "400":
                    out.append(
                        (s.labels["status"], s.labels["method"], s.labels["route"], int(s.value))
                    )
        return sorted(out, key=lambda r: (r[0], -r[3], r[2]))

    def render(self) -> Response:
        """The text exposition format."""
        return Response(generate_latest(self.registry), media_type=CONTENT_TYPE_LATEST)


class MetricsMiddleware(HttpMiddleware):
    """Count and time every HTTP request by its route template (a plain ASGI middleware)."""

    def __init__(self, app: ASGIApp, metrics: Metrics) -> None:
        super().__init__(app)
        self.metrics = metrics

    async def http(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Time the request and count it by its route template and status."""
        t0 = time.perf_counter()
        status = [500]

        async def send_status(message: Message) -> None:
            if message["type"] == "http.response.start":
                status[0] = int(message["status"])
            await send(message)

        try:
            await self.app(scope, receive, send_status)
        finally:
            route: Any = scope.get("route")
            path = getattr(route, "path", "unmatched")
            self.metrics.observe(scope["method"], path, status[0], time.perf_counter() - t0)


def install_metrics(app: FastAPI, metrics: Metrics) -> None:
    """Count and time every request by its route template."""
    app.add_middleware(MetricsMiddleware, metrics=metrics)
