"""``servo-sim lab``: the web page (Starlette on uvicorn) and its small JSON API.

Everything is served from this package (uPlot is vendored under ``static/``), so the page
works with no network. The page polls ``/api/runs/<id>?since=N`` for new rows while a run goes.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import Any

from servo_sim.tools.foxglove_bridge import LOOPBACK, warn_if_exposed

STATIC = Path(__file__).parent / "static"
DEFAULT_PORT = 8080
USER_ERRORS: tuple[type[Exception], ...] = (ValueError, KeyError, TypeError)


def _user_errors() -> tuple[type[Exception], ...]:
    from controllers.base import GainError
    from motor_sim.bondgraph import BondGraphError
    from motor_sim.plant import PlantError
    from servo_sim.experiment.located_yaml import ConfigError

    return (ConfigError, PlantError, GainError, BondGraphError, *USER_ERRORS)


def _number(value: Any) -> Any:
    """The page sends infinite values as the strings "inf" / "-inf" (JSON has none)."""
    if isinstance(value, str) and value.strip().lower() in ("inf", "+inf", "-inf", "nan"):
        return float(value)
    return value


def _numbers(values: dict[str, Any] | None) -> dict[str, Any]:
    return {k: _number(v) for k, v in (values or {}).items()}


def build_overrides(body: dict[str, Any], scenario: dict[str, Any]) -> dict[str, Any]:
    """Experiment overrides (dotted keys) from the page's form."""
    overrides: dict[str, Any] = {"sweep": None}
    if body.get("duration") is not None:
        overrides["duration"] = float(body["duration"])
    gains = dict(body.get("gains") or {})
    kind = body.get("kind")
    if scenario["controllers"]:
        if kind and kind != scenario["controllers"][0]["kind"]:
            overrides["controllers.0"] = {"type": kind, "gains": gains}
        else:
            for name, value in gains.items():
                overrides[f"controllers.0.gains.{name}"] = value
    for name, value in (body.get("plant") or {}).items():
        overrides[f"plant.{name}"] = float(value)
    return overrides


def create_app(out_dir: Path) -> Any:
    """The lab's ASGI application; its runs go to ``out_dir``."""
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.requests import Request
    from starlette.responses import FileResponse, JSONResponse, PlainTextResponse, Response
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    from servo_sim.lab import catalog
    from servo_sim.lab.runner import Runner
    from servo_sim.lab.views import ModelViews

    runner = Runner(out_dir)
    views = ModelViews(out_dir / "graphs")
    files = catalog.scenario_files()
    scenarios = {name: catalog.describe_scenario(name, path) for name, path in files.items()}

    @contextlib.asynccontextmanager
    async def lifespan(app: Any):
        yield
        runner.stop_all()

    async def index(request: Request) -> Response:
        return FileResponse(STATIC / "index.html")

    async def api_catalog(request: Request) -> Response:
        return JSONResponse(
            {"scenarios": list(scenarios.values()), "controllers": catalog.controllers()}
        )

    def _run(request: Request):
        run = runner.runs.get(int(request.path_params["run_id"]))
        if run is None:
            raise KeyError(f"no run {request.path_params['run_id']}")
        return run

    async def api_gain(request: Request) -> Response:
        body = await request.json()
        run = runner.runs.get(int(body["run_id"])) if body.get("run_id") else None
        gains = _numbers(body.get("gains"))
        # In a worker thread: a change during a ROS run waits for the node (seconds under load),
        # which must not hold up the live plots' requests.
        answer = await run_in_threadpool(
            runner.set_gain, run, body["kind"], gains, body["name"], _number(body["value"])
        )
        return JSONResponse(answer)

    async def api_start(request: Request) -> Response:
        body = await request.json()
        scenario = scenarios.get(body.get("scenario", ""))
        if scenario is None:
            return JSONResponse({"error": f"unknown scenario {body.get('scenario')!r}"}, 400)
        kind = body.get("kind")
        gains = _numbers(body.get("gains"))
        body["gains"] = gains
        for name, value in gains.items():
            reason = catalog.check_gain(kind, gains, name, value) if kind else None
            if reason:
                return JSONResponse({"error": reason}, 400)
        try:
            exp = catalog.load_scenario(files[scenario["name"]], build_overrides(body, scenario))
        except _user_errors() as err:
            return JSONResponse({"error": str(err)}, 400)
        mode = "ros" if body.get("mode") == "ros" else "in-process"
        label = body.get("label") or scenario["title"]
        run = runner.start(exp, mode, label)
        return JSONResponse({"id": run.id})

    async def api_run(request: Request) -> Response:
        since = int(request.query_params.get("since", "0"))
        return JSONResponse(_run(request).snapshot(since))

    async def api_bag(request: Request) -> Response:
        run = _run(request)
        return FileResponse(run.out / "bag.zip", filename=f"{run.out.name}-bag.zip")

    async def api_csv(request: Request) -> Response:
        run = _run(request)
        return FileResponse(run.out / "run.csv", filename=f"{run.out.name}.csv")

    def _scenario_model(request: Request) -> str:
        name = request.path_params["scenario"]
        if name not in scenarios:
            raise KeyError(f"no scenario {name!r}")
        return scenarios[name]["model_file"]

    async def api_graph(request: Request) -> Response:
        png = await run_in_threadpool(views.picture, _scenario_model(request), "bond_graph")
        return FileResponse(png)

    async def api_equations(request: Request) -> Response:
        return PlainTextResponse(views.equations(_scenario_model(request)))

    async def api_diagram(request: Request) -> Response:
        """``?model=FILE&view=bond_graph|block_diagram``: a model's picture (plant or a
        bond-graph controller's model file)."""
        model = request.query_params.get("model", "")
        view = request.query_params.get("view", "bond_graph")
        try:
            return FileResponse(await run_in_threadpool(views.picture, model, view))
        except _user_errors() as err:
            return PlainTextResponse(str(err), 400)

    async def api_model_equations(request: Request) -> Response:
        try:
            return PlainTextResponse(views.equations(request.query_params.get("model", "")))
        except _user_errors() as err:
            return PlainTextResponse(str(err), 400)

    routes = [
        Route("/", index),
        Route("/api/catalog", api_catalog),
        Route("/api/gain", api_gain, methods=["POST"]),
        Route("/api/runs", api_start, methods=["POST"]),
        Route("/api/runs/{run_id:int}", api_run),
        Route("/api/runs/{run_id:int}/bag.zip", api_bag),
        Route("/api/runs/{run_id:int}/run.csv", api_csv),
        Route("/api/graph/{scenario}.png", api_graph),
        Route("/api/equations/{scenario}", api_equations),
        Route("/api/diagram.png", api_diagram),
        Route("/api/equations", api_model_equations),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    app = Starlette(routes=routes, lifespan=lifespan)
    app.state.runner = runner
    return app


def add_subparser(subparsers: Any) -> None:
    """``servo-sim lab [--port PORT] [--host HOST] [--out DIR]``."""
    p = subparsers.add_parser(
        "lab", help="the lab: a local web page to run scenarios, turn gains and watch the loop"
    )
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT})")
    p.add_argument(
        "--host", default=LOOPBACK, help=f"address to bind (default {LOOPBACK}; others warn)"
    )
    p.add_argument("--out", default="runs/lab", help="directory of the lab's runs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve the lab until Ctrl-C; running ROS runs are stopped on the way out."""
    import uvicorn

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be in 0..65535, got {args.port}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    warn_if_exposed(args.host, "the lab")
    config = uvicorn.Config(
        create_app(out), host=args.host, port=args.port, log_level="warning", lifespan="on"
    )
    server = uvicorn.Server(config)
    original = server.startup

    async def startup(sockets=None) -> None:
        await original(sockets=sockets)
        if server.started:
            port = server.servers[0].sockets[0].getsockname()[1]
            print(f"servo-sim lab on http://{args.host}:{port} (Ctrl-C to stop)", flush=True)

    server.startup = startup
    with contextlib.suppress(KeyboardInterrupt):  # uvicorn re-raises Ctrl-C after shutdown
        server.run()
    if not server.started:
        print(f"servo-sim lab: cannot listen on {args.host}:{args.port}", file=sys.stderr)
        return 2
    print("servo-sim lab: stopped", flush=True)
    return 0
