"""``servo-sim lab``: the web page (Starlette on uvicorn) and its small JSON API.

Everything is served from this package (uPlot is vendored under ``static/``), so the page
works with no network. The page polls ``/api/runs/<id>?since=N`` for new rows while a run goes.

What a request names (a static file, a scenario, a model file, a run) is looked up by name in
what the lab offers; no path from a request reaches ``open()``. Every input goes through
:mod:`servo_sim.lab.inputs`: a client error is a 4xx with ``{"error": "..."}``, a body over
:data:`~servo_sim.lab.inputs.MAX_BODY` a 413, a run beyond the lab's limit a 429; only a bug
in the lab is a 500.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from pathlib import Path
from typing import Any

from servo_sim import termination
from servo_sim.lab import inputs
from servo_sim.lab.inputs import MAX_RUNS, LabError
from servo_sim.tools.foxglove_bridge import LOOPBACK, warn_if_exposed

STATIC = Path(__file__).parent / "static"
DEFAULT_PORT = 8080
#: The fields of the page's requests.
GAIN_FIELDS = ("kind", "name", "value", "gains", "run_id")
RUN_FIELDS = ("scenario", "kind", "gains", "plant", "duration", "mode", "label")
MODES = ("in-process", "ros")
#: Characters of a run's label at most.
MAX_LABEL = 200


def static_files() -> dict[str, Path]:
    """Name -> path of the page's files (``static/``): the only files served as they are."""
    return {p.name: p for p in sorted(STATIC.iterdir()) if p.is_file() and not p.is_symlink()}


def build_overrides(
    scenario: dict[str, Any],
    kind: str | None,
    gains: dict[str, Any],
    plant: dict[str, float],
    duration: float | None,
) -> dict[str, Any]:
    """Experiment overrides (dotted keys) from the page's checked form."""
    overrides: dict[str, Any] = {"sweep": None}
    if duration is not None:
        overrides["duration"] = duration
    if scenario["controllers"]:
        if kind != scenario["controllers"][0]["kind"]:
            overrides["controllers.0"] = {"type": kind, "gains": gains}
        else:
            for name, value in gains.items():
                overrides[f"controllers.0.gains.{name}"] = value
    for name, value in plant.items():
        overrides[f"plant.{name}"] = value
    return overrides


def create_app(out_dir: Path, max_runs: int = MAX_RUNS) -> Any:
    """The lab's ASGI application; its runs go to ``out_dir``, at most ``max_runs`` at once."""
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.exceptions import HTTPException
    from starlette.middleware import Middleware
    from starlette.middleware.body_limit import RequestBodyLimitMiddleware
    from starlette.requests import Request
    from starlette.responses import FileResponse, JSONResponse, PlainTextResponse, Response
    from starlette.routing import Route

    from controllers.registry import LAWS, default_gains
    from servo_sim.errors import USER_ERRORS
    from servo_sim.lab import catalog
    from servo_sim.lab.runner import Runner
    from servo_sim.lab.views import VIEWS, ModelViews

    runner = Runner(out_dir, max_runs)
    views = ModelViews(out_dir / "graphs")
    files = catalog.scenario_files()
    scenarios = {name: catalog.describe_scenario(name, path) for name, path in files.items()}
    models = catalog.model_files()
    static = static_files()
    #: each closed-loop scenario's own gains, as the law takes them (the check of a change)
    base_gains = {
        name: catalog.load_scenario(path).controllers[0].gains
        for name, path in files.items()
        if scenarios[name]["controllers"]
    }

    @contextlib.asynccontextmanager
    async def lifespan(app: Any):
        yield
        await run_in_threadpool(runner.stop_all)

    def _run(request: Request):
        run_id = inputs.integer(request.path_params["run_id"], "run id")
        return inputs.known(run_id, runner.runs, "run")

    def _scenario(name: Any, status: int = 400) -> dict[str, Any]:
        return inputs.known(inputs.text(name, "scenario"), scenarios, "scenario", status)

    def _gains(kind: str, values: Any) -> dict[str, Any]:
        """The page's gains of ``kind`` as the law takes them (model files by name)."""
        offered = default_gains(kind)
        out = {}
        for name, value in inputs.mapping(values, "gains").items():
            inputs.known(name, offered, f"{kind} gain", 400)
            out[name] = catalog.run_value(name, inputs.scalar(value, f"gains.{name}"), models)
        return out

    async def index(request: Request) -> Response:
        inputs.query(request.query_params, ())
        return FileResponse(static["index.html"])

    async def static_file(request: Request) -> Response:
        inputs.query(request.query_params, ())
        return FileResponse(inputs.known(request.path_params["name"], static, "static file"))

    offer = JSONResponse(
        {"scenarios": list(scenarios.values()), "controllers": catalog.controllers()}
    ).body

    async def api_catalog(request: Request) -> Response:
        inputs.query(request.query_params, ())
        return Response(offer, media_type="application/json")

    async def api_gain(request: Request) -> Response:
        body = inputs.json_object(await request.body(), GAIN_FIELDS)
        kind = inputs.choice(body.get("kind"), "kind", LAWS)
        name = inputs.text(body.get("name"), "name")
        inputs.known(name, default_gains(kind), f"{kind} gain", 400)
        if "value" not in body:
            raise LabError("value: missing")
        gains = _gains(kind, body.get("gains"))
        run = None
        if body.get("run_id") is not None:
            run_id = body["run_id"]
            if isinstance(run_id, bool) or not isinstance(run_id, int):
                raise LabError(f"run_id must be an integer, got {inputs.shown(run_id)}")
            run = inputs.known(run_id, runner.runs, "run")
        try:  # a value the law cannot take is the page's answer, shown at the field
            value = catalog.run_value(name, inputs.scalar(body["value"], name), models)
        except LabError as err:
            return JSONResponse({"ok": False, "message": str(err)})
        if run is None or run.mode != "ros":  # the law's check, here: well under a millisecond
            return JSONResponse(runner.set_gain(run, kind, gains, name, value))
        # In a worker thread: a change during a ROS run waits for the node (seconds under load),
        # which must not hold up the live plots' requests.
        answer = await run_in_threadpool(runner.set_gain, run, kind, gains, name, value)
        return JSONResponse(answer)

    async def api_start(request: Request) -> Response:
        body = inputs.json_object(await request.body(), RUN_FIELDS)
        scenario = _scenario(body.get("scenario"))
        first = scenario["controllers"][0]["kind"] if scenario["controllers"] else None
        kind = first if body.get("kind") is None else inputs.choice(body["kind"], "kind", LAWS)
        if first is None and kind is not None:
            raise LabError(f"scenario {scenario['name']} runs open loop: it takes no controller")
        gains = _gains(kind, body.get("gains")) if kind else {}
        if not kind and inputs.mapping(body.get("gains"), "gains"):
            raise LabError(f"scenario {scenario['name']} runs open loop: it takes no gains")
        context = dict(base_gains.get(scenario["name"], {})) if kind == first else {}
        context |= gains
        for name, value in gains.items():
            reason = catalog.check_gain(kind, context, name, value)
            if reason:
                raise LabError(reason)
        fields = {p["name"] for p in scenario["plant"]}
        plant = {}
        for name, value in inputs.mapping(body.get("plant"), "plant").items():
            inputs.known(name, dict.fromkeys(fields), "plant parameter", 400)
            plant[name] = inputs.number(value, f"plant.{name}")
        duration = body.get("duration")
        if duration is not None:
            duration = inputs.number(duration, "duration")
            if duration <= 0:
                raise LabError(f"duration must be > 0 s, got {duration:g}")
        mode = inputs.choice(body.get("mode", "in-process"), "mode", MODES)
        label = inputs.text(body.get("label") or scenario["title"], "label", MAX_LABEL)
        overrides = build_overrides(scenario, kind, gains, plant, duration)
        exp = await run_in_threadpool(catalog.load_scenario, files[scenario["name"]], overrides)
        run = await run_in_threadpool(runner.start, exp, mode, label)  # may derive a model
        return JSONResponse({"id": run.id})

    async def api_run(request: Request) -> Response:
        query = inputs.query(request.query_params, ("since",))
        since = inputs.integer(query.get("since", "0"), "since")
        return JSONResponse(_run(request).snapshot(since))

    async def api_stop(request: Request) -> Response:
        run = _run(request)
        runner.stop(run)
        return JSONResponse({"id": run.id, "status": run.status})

    def _output(request: Request, name: str, filename: str) -> Response:
        inputs.query(request.query_params, ())
        run = _run(request)
        path = run.out / name
        if run.status != "done" or not path.is_file():
            raise LabError(f"run {run.id} has no {name}: it is {run.status}", 409)
        return FileResponse(path, filename=filename)

    async def api_bag(request: Request) -> Response:
        run = _run(request)
        return _output(request, "bag.zip", f"{run.out.name}-bag.zip")

    async def api_csv(request: Request) -> Response:
        run = _run(request)
        return _output(request, "run.csv", f"{run.out.name}.csv")

    def _scenario_model(request: Request) -> Path:
        inputs.query(request.query_params, ())
        scenario = _scenario(request.path_params["scenario"], 404)
        return catalog.model_path(scenario["model_file"], models)

    async def api_graph(request: Request) -> Response:
        png = await run_in_threadpool(views.picture, _scenario_model(request), "bond_graph")
        return FileResponse(png)

    async def api_equations(request: Request) -> Response:
        return PlainTextResponse(await run_in_threadpool(views.equations, _scenario_model(request)))

    def _query_model(request: Request, *extra: str) -> tuple[Path, dict[str, str]]:
        query = inputs.query(request.query_params, ("model", *extra))
        if "model" not in query:
            raise LabError("query parameter model: missing (a model file's name, e.g. dc_motor)")
        return catalog.model_path(query["model"], models), query

    async def api_diagram(request: Request) -> Response:
        """``?model=NAME&view=bond_graph|block_diagram``: a model's picture (the plant's or a
        bond-graph controller's model file, by its name in ``config/models``)."""
        path, query = _query_model(request, "view")
        view = inputs.choice(query.get("view", "bond_graph"), "view", VIEWS)
        return FileResponse(await run_in_threadpool(views.picture, path, view))

    async def api_model_equations(request: Request) -> Response:
        path, _ = _query_model(request)
        return PlainTextResponse(await run_in_threadpool(views.equations, path))

    async def lab_error(request: Request, err: Exception) -> Response:
        status = err.status if isinstance(err, LabError) else 400
        return JSONResponse({"error": str(err)}, status)

    async def http_error(request: Request, err: Exception) -> Response:
        assert isinstance(err, HTTPException)
        return JSONResponse({"error": err.detail}, err.status_code, headers=err.headers)

    async def server_error(request: Request, err: Exception) -> Response:
        return JSONResponse({"error": "internal error of the lab (its terminal shows it)"}, 500)

    run_path = "/api/runs/{run_id}"
    routes = [
        Route("/", index),
        Route("/static/{name}", static_file),
        Route("/api/catalog", api_catalog),
        Route("/api/gain", api_gain, methods=["POST"]),
        Route("/api/runs", api_start, methods=["POST"]),
        Route(run_path, api_run),
        Route(f"{run_path}/stop", api_stop, methods=["POST"]),
        Route(f"{run_path}/bag.zip", api_bag),
        Route(f"{run_path}/run.csv", api_csv),
        Route("/api/graph/{scenario}.png", api_graph),
        Route("/api/equations/{scenario}", api_equations),
        Route("/api/diagram.png", api_diagram),
        Route("/api/equations", api_model_equations),
    ]
    handlers = {
        **dict.fromkeys(USER_ERRORS, lab_error),
        HTTPException: http_error,
        Exception: server_error,
    }
    # A body declared too long is refused first (as JSON); one sent chunked is cut as it
    # arrives by Starlette's limit, inside, whose 413 the handlers then answer as JSON.
    limits = [
        Middleware(_DeclaredLength),
        Middleware(RequestBodyLimitMiddleware, max_body_size=inputs.MAX_BODY),
    ]
    app = Starlette(
        routes=routes, lifespan=lifespan, exception_handlers=handlers, middleware=limits
    )
    app.state.runner = runner
    return app


class _DeclaredLength:
    """ASGI middleware: a body declared longer than MAX_BODY is a JSON 413 before any route
    runs (Starlette's body limit answers that case in plain text)."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        from starlette.datastructures import Headers
        from starlette.responses import JSONResponse

        if scope["type"] == "http":
            length = Headers(scope=scope).get("content-length", "0")
            if not length.isdigit() or int(length) > inputs.MAX_BODY:
                answer = JSONResponse(
                    {"error": f"body over {inputs.MAX_BODY} bytes (or a bad Content-Length)"}, 413
                )
                await answer(scope, receive, send)
                return
        await self.app(scope, receive, send)


#: What a lab bound beyond loopback lets anyone do (its warning's words).
LAB_EXPOSES = (
    "open the lab's page, start runs (up to --max-runs at once), change their gains and download "
    "their bags and CSVs (no password, no TLS; only the lab's own files are served)"
)


def add_subparser(subparsers: Any) -> None:
    """``servo-sim lab [--port PORT] [--host HOST] [--out DIR] [--max-runs N]``."""
    from servo_sim.cli_options import port

    p = subparsers.add_parser(
        "lab", help="the lab: a local web page to run scenarios, turn gains and watch the loop"
    )
    p.add_argument("--port", type=port, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT})")
    p.add_argument(
        "--host", default=LOOPBACK, help=f"address to bind (default {LOOPBACK}; others warn)"
    )
    p.add_argument("--out", default="runs/lab", help="directory of the lab's runs")
    p.add_argument(
        "--max-runs",
        type=int,
        default=MAX_RUNS,
        help=f"runs going at once at most; more are refused (default {MAX_RUNS})",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve the lab until Ctrl-C (exit 0), SIGTERM (143) or SIGHUP (129); running runs are
    stopped on the way out, their nodes as on Ctrl-C (:mod:`servo_sim.termination`)."""
    import uvicorn

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be in 0..65535, got {args.port}")
    if args.max_runs < 1:
        raise ValueError(f"--max-runs must be >= 1, got {args.max_runs}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    warn_if_exposed(args.host, "the lab", LAB_EXPOSES.replace("--max-runs", str(args.max_runs)))
    config = uvicorn.Config(
        create_app(out, args.max_runs),
        host=args.host,
        port=args.port,
        log_level="warning",
        lifespan="on",
    )
    server = uvicorn.Server(config)
    original = server.startup

    async def startup(sockets=None) -> None:
        await original(sockets=sockets)
        if server.started:
            port = server.servers[0].sockets[0].getsockname()[1]
            print(f"servo-sim lab on http://{args.host}:{port} (Ctrl-C to stop)", flush=True)

    server.startup = startup

    def stop(signum: int) -> None:
        """Ctrl-C, SIGTERM, SIGHUP: shut down (runs stopped), a second Ctrl-C at once. uvicorn
        takes SIGINT and SIGTERM itself while it serves and raises them again once stopped."""
        server.force_exit = server.should_exit and signum == signal.SIGINT
        server.should_exit = True

    with termination.flagged(stop):
        server.run()
    if not server.started:
        print(f"servo-sim lab: cannot listen on {args.host}:{args.port}", file=sys.stderr)
        return 2
    signum = termination.received()
    if signum in (None, signal.SIGINT):
        print("servo-sim lab: stopped", flush=True)
        return 0
    print(f"servo-sim lab: stopped by {termination.name(signum)}", flush=True)
    return termination.exit_code(signum)
