"""REST API, web HMI and pilot app of the definition service (FastAPI, served by uvicorn in-process).

Every ``/api`` route needs ``Authorization: Bearer <token>``. Versions travel as ETags (``"<version>"``);
``PUT`` needs ``If-Match`` (428 without it, 409 when stale); actions accept an optional ``If-Match``.
Error bodies are ``{"detail": ..., "message": "<one sentence>"}``. No script comes from the internet:
the pages and their scripts are files of this package, and the Swagger UI (a CDN page) is switched off;
the OpenAPI document is at ``/openapi.json``: the bearer token as a security scheme, and every status an
operation can answer (:func:`_document_errors`, held by a schemathesis run in the suite). ``OPTIONS`` on
any API path answers 204 with ``Allow`` listing its methods; a method a path does not have is 405 with
the same ``Allow``.
"""

import json
import logging
import threading
import time
from collections.abc import Awaitable, Callable, MutableMapping
from pathlib import Path
from typing import Annotated, Any

import uvicorn
from fastapi import Body, Depends, FastAPI, Header, Query, Request, Response
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.responses import FileResponse, JSONResponse, PlainTextResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field

from services.definition.access import Actor, authenticate, can_see
from services.definition.errors import (
    AuthError,
    ForbiddenError,
    NotFoundError,
    UnavailableError,
    VersionConflict,
)
from services.definition.samples import template_mission
from services.definition.usecases import Missions, MissionView
from services.definition.web.preview import PreviewRenderer
from shared.config import DefinitionSettings
from shared.errors import DeadlineError, InputError, MdsError
from shared.messages.mission import MissionSpec

__all__ = ["BodyLimit", "WebServer", "create_app"]

_log = logging.getLogger(__name__)

STATIC = Path(__file__).parent / "static"
MissionId = Annotated[str, PathParam(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$")]
Live = Callable[[str], dict[str, Any] | None]

_STATUS: tuple[tuple[type[Exception], int], ...] = (
    (AuthError, 401),
    (ForbiddenError, 403),
    (NotFoundError, 404),
    (VersionConflict, 409),
    (InputError, 422),
    (UnavailableError, 503),
)

_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": (
        "default-src 'self'; img-src 'self' data: blob:; object-src 'none'; frame-ancestors 'none'"
    ),
}


class ApproveBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    pilot_id: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$")
    scheduled_date: str | None = Field(default=None, max_length=32, description="YYYY-MM-DD")


class BodyLimit:
    """ASGI middleware: refuse request bodies above ``limit`` bytes with 413, declared or streamed, and
    JSON bodies nested too deeply to decode (lists in lists thousands deep overflow the decoder's stack)
    with 422."""

    def __init__(self, app: Any, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: MutableMapping[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.limit):
            await self._refuse(send)
            return
        if scope.get("method") not in ("POST", "PUT", "PATCH"):
            await self.app(scope, receive, send)
            return
        # Buffer the body (at most ``limit`` bytes) so a streamed, undeclared body is held to it too.
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.limit:
                await self._refuse(send)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        if b"json" in (dict(scope.get("headers") or []).get(b"content-type") or b"") and _too_deep(body):
            await self._respond(send, 422, {
                "detail": [{"loc": ["body"], "field": "body", "msg": "nested too deeply",
                            "type": "json_depth"}],
                "message": "body: JSON nested too deeply to be decoded (lists or objects thousands deep)"})
            return
        replayed = False

        async def replay() -> dict[str, Any]:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            result: dict[str, Any] = await receive()
            return result

        await self.app(scope, replay, send)

    async def _refuse(self, send: Callable[[dict[str, Any]], Awaitable[None]]) -> None:
        await self._respond(send, 413, {"detail": "payload too large",
                                        "message": f"the request body exceeds {self.limit} bytes"})

    @staticmethod
    async def _respond(send: Callable[[dict[str, Any]], Awaitable[None]], status: int, content: dict[str, Any]
                       ) -> None:
        body = json.dumps(content).encode()
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


def _too_deep(body: bytes) -> bool:
    """Whether decoding ``body`` as JSON overflows the decoder's recursion (other faults are the
    framework's to report)."""
    try:
        json.loads(body)
    except RecursionError:
        return True
    except ValueError:
        return False
    return False


class ErrorBody(BaseModel):
    """Every error answer: ``message`` one sentence for people, ``detail`` the same or, for a request
    that fails validation, one entry per field at fault."""

    detail: str | list[dict[str, Any]]
    message: str


_ERROR_TEXT = {
    401: "no token, or a token nobody holds",
    403: "the caller may see the mission but not do this to it",
    404: "no such mission (or notification), or not one the caller may see; or nothing calculated yet",
    405: "the path does not have this method (see Allow)",
    409: "the mission changed since the version the caller read (If-Match)",
    413: "the request body is larger than the service takes",
    422: "the request is invalid (a field, an If-Match that is no version, a step the lifecycle refuses)",
    428: "If-Match is required",
    503: "a service this step needs (calculation, notifications, the drone interface) did not answer",
}


def _document_errors(schema: dict[str, Any]) -> dict[str, Any]:
    """Mark each discriminated union variant's ``kind`` required (the API cannot tell the variants apart
    without it, whatever Python defaults say) and add to each operation of an OpenAPI document the error
    statuses it can answer, from what the operation is: authenticated (401), about one mission or
    notification (404), with a body (413, 422), with If-Match (409, 422), a lifecycle step or a change
    (403, 422), a step that asks another service (503), a PUT (428)."""
    for path, item in schema.get("paths", {}).items():
        for method, op in item.items():
            if method not in ("get", "put", "post", "delete", "patch"):
                continue
            params = {p.get("name") for p in op.get("parameters", [])}
            codes = {405}
            if op.get("security"):
                codes.add(401)
            if "mission_id" in params or "notification_id" in params:
                codes.add(404)
            if "requestBody" in op:
                codes |= {413, 422}
            if "If-Match" in params:
                codes |= {409, 422}
            if method in ("put", "post") and path.startswith("/api/missions/"):
                codes |= {403, 422}
            if path.endswith(("/generate", "/start", "/approve", "/end", "/decline", "/cancel")):
                codes.add(503)
            if method == "put":
                codes.add(428)
            if params & {"width", "height", "sensor", "waypoint_index"} or path.startswith("/api/pilot"):
                codes |= {403, 422}  # a role's own: pilots' inbox, authors' list of pilots
            responses = op.setdefault("responses", {})
            for code in sorted(codes):  # 422 too: this service's body, not FastAPI's HTTPValidationError
                responses[str(code)] = {
                    "description": _ERROR_TEXT[code],
                    "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}},
                }
    schemas = schema.setdefault("components", {}).setdefault("schemas", {})
    for variant in schemas.values():  # a discriminated union's variant: its kind tells it apart, required
        kind = variant.get("properties", {}).get("kind", {})
        if "const" in kind and "kind" not in variant.setdefault("required", []):
            variant["required"].append("kind")
    schemas.pop("HTTPValidationError", None)
    schemas.pop("ValidationError", None)
    schemas["ErrorBody"] = ErrorBody.model_json_schema()
    return schema


def _etag(version: int) -> str:
    return f'"{version}"'


def _if_match(value: str | None) -> int | None:
    if value is None:
        return None
    text = value.strip().removeprefix("W/").strip('"')
    if not text.isdigit():
        raise InputError(f"If-Match: {value!r} is not a mission version (send the ETag you read)")
    return int(text)


def _mission_response(view: MissionView, status: int = 200) -> JSONResponse:
    return JSONResponse(view.as_json(), status_code=status, headers={"ETag": _etag(view.record.version)})


def create_app(missions: Missions, settings: DefinitionSettings, *, live: Live | None = None) -> FastAPI:
    """The ASGI application: REST API under ``/api``, the HMI at ``/``, the pilot app at ``/pilot``."""
    app = FastAPI(
        title="MDS mission definition",
        version="1",
        description="Missions, their lifecycle, pilot notifications and flight-plan downloads.",
        docs_url=None,
        redoc_url=None,
    )

    @app.exception_handler(MdsError)
    async def _mds_error(_: Request, exc: MdsError) -> JSONResponse:
        for kind, status in _STATUS:
            if isinstance(exc, kind):
                headers = {"WWW-Authenticate": "Bearer"} if status == 401 else None
                return JSONResponse(
                    {"detail": str(exc), "message": str(exc)}, status_code=status, headers=headers
                )
        _log.error("unmapped error: %s", exc)
        return JSONResponse({"detail": str(exc), "message": str(exc)}, status_code=500)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors = exc.errors()
        fields = [".".join(str(p) for p in err["loc"] if p != "body") or "body" for err in errors]
        message = "; ".join(f"{f}: {err['msg']}" for f, err in zip(fields, errors, strict=True))[:2000]
        detail = [
            {"loc": list(err["loc"]), "field": f, "msg": err["msg"], "type": err["type"]}
            for f, err in zip(fields, errors, strict=True)
        ][:50]
        return JSONResponse({"detail": detail, "message": message}, status_code=422)

    @app.middleware("http")
    async def _security_headers(request: Request, call_next: Any) -> Response:
        response: Response = await call_next(request)
        for name, value in _HEADERS.items():
            response.headers.setdefault(name, value)
        if request.url.path.startswith("/api"):
            response.headers.setdefault("Cache-Control", "no-store")
        return response

    bearer = HTTPBearer(auto_error=False, description="the token `mds user add` printed")

    def actor(credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]) -> Actor:
        header = None if credentials is None else f"{credentials.scheme} {credentials.credentials}"
        return authenticate(missions.repo, header)

    Who = Annotated[Actor, Depends(actor)]
    IfMatch = Annotated[str | None, Header(alias="If-Match")]

    # -- identity, schema, template

    @app.get("/api/me", tags=["access"])
    def me(who: Who) -> dict[str, str]:
        return {"id": who.id, "role": who.role, "display_name": who.display_name}

    @app.get("/api/schema/mission", tags=["missions"])
    def mission_schema() -> dict[str, Any]:
        """JSON Schema of a mission (``$ref``s inlined): the HMI renders its forms from it."""
        return MissionSpec.json_schema()

    @app.get("/api/template", tags=["missions"])
    def template() -> dict[str, Any]:
        """A small valid mission to start from."""
        return template_mission().model_dump(mode="json")

    # -- missions

    @app.get("/api/missions", tags=["missions"])
    def list_missions(who: Who) -> list[dict[str, Any]]:
        return [v.as_json() for v in missions.list_for(who)]

    @app.post("/api/missions", status_code=201, tags=["missions"])
    def define(who: Who, spec: Annotated[MissionSpec, Body()]) -> JSONResponse:
        record = missions.create(who, spec)
        return _mission_response(missions.view(who, record.id), 201)

    @app.get("/api/missions/{mission_id}", tags=["missions"])
    def read(who: Who, mission_id: MissionId) -> JSONResponse:
        return _mission_response(missions.view(who, mission_id))

    @app.put("/api/missions/{mission_id}", tags=["missions"])
    def modify(
        who: Who, mission_id: MissionId, spec: Annotated[MissionSpec, Body()], if_match: IfMatch = None
    ) -> JSONResponse:
        version = _if_match(if_match)
        if version is None:
            return JSONResponse(
                {
                    "detail": "If-Match required",
                    "message": "send If-Match with the ETag of the version you edited",
                },
                status_code=428,
            )
        missions.modify(who, mission_id, spec, version)
        return _mission_response(missions.view(who, mission_id))

    @app.post("/api/missions/{mission_id}/clone", status_code=201, tags=["missions"])
    def clone(who: Who, mission_id: MissionId) -> JSONResponse:
        record = missions.clone(who, mission_id)
        return _mission_response(missions.view(who, record.id), 201)

    @app.post("/api/missions/{mission_id}/generate", tags=["lifecycle"])
    def generate(who: Who, mission_id: MissionId, if_match: IfMatch = None) -> JSONResponse:
        """Have the calculation service compute the flight plan, measurement plan and trajectory."""
        missions.generate(who, mission_id, _if_match(if_match))
        return _mission_response(missions.view(who, mission_id))

    @app.post("/api/missions/{mission_id}/approve", tags=["lifecycle"])
    def approve(who: Who, mission_id: MissionId, body: ApproveBody, if_match: IfMatch = None) -> JSONResponse:
        """Assign a pilot and notify them."""
        missions.approve(
            who,
            mission_id,
            body.pilot_id,
            scheduled_date=body.scheduled_date,
            expected_version=_if_match(if_match),
        )
        return _mission_response(missions.view(who, mission_id))

    def _step(name: str, summary: str) -> None:
        method = getattr(missions, name)

        def step(who: Who, mission_id: MissionId, if_match: IfMatch = None) -> JSONResponse:
            record = method(who, mission_id, _if_match(if_match))
            if not can_see(who, record):  # a pilot who declined no longer sees the mission
                body = {"id": record.id, "state": record.state.value, "version": record.version}
                return JSONResponse(body, headers={"ETag": _etag(record.version)})
            return _mission_response(missions.view(who, mission_id))

        path = {"start_flight": "start"}.get(name, name)
        app.post(f"/api/missions/{{mission_id}}/{path}", tags=["lifecycle"], summary=summary, name=name)(step)

    _step("cancel", "Cancel a mission before it flies (author)")
    _step("accept", "Accept an approved mission (assigned pilot)")
    _step("decline", "Decline an approved mission (assigned pilot)")
    _step("start_flight", "Upload the verified mission to its vehicle, arm and start it (assigned pilot)")
    _step("end", "End a flown mission (assigned pilot)")

    @app.get("/api/missions/{mission_id}/audit", tags=["missions"])
    def audit(who: Who, mission_id: MissionId) -> list[dict[str, Any]]:
        return [
            {
                "seq": e.seq,
                "actor_id": e.actor_id,
                "action": e.action,
                "from_state": e.from_state,
                "to_state": e.to_state,
                "version": e.version,
                "at_unix_s": e.at_unix_s,
                "detail": e.detail,
            }
            for e in missions.audit(who, mission_id)
        ]

    # -- visualisation and downloads

    @app.get("/api/missions/{mission_id}/calc", tags=["visualise"])
    def calc(who: Who, mission_id: MissionId) -> dict[str, Any]:
        """Everything the calculation produced: flight plan, measurement plan, prediction summary, exports."""
        return missions.calc_reply(who, mission_id).model_dump(mode="json")

    @app.get("/api/missions/{mission_id}/text", response_class=PlainTextResponse, tags=["visualise"])
    def text(who: Who, mission_id: MissionId) -> str:
        return missions.text(who, mission_id)

    def _download(content: str, media_type: str, filename: str) -> Response:
        return Response(
            content,
            media_type=media_type,
            headers={"Content-Disposition": f'attachment; filename="{filename}"'},
        )

    @app.get("/api/missions/{mission_id}/mission.waypoints", tags=["downloads"])
    def wpl(who: Who, mission_id: MissionId) -> Response:
        """The flight plan as a QGC WPL 110 (MAVLink mission) file."""
        return _download(
            missions.calc_reply(who, mission_id).wpl_text, "text/plain", f"{mission_id}.waypoints"
        )

    @app.get("/api/missions/{mission_id}/mission.plan", tags=["downloads"])
    def plan(who: Who, mission_id: MissionId) -> Response:
        """The flight plan as a QGroundControl .plan file."""
        return _download(
            missions.calc_reply(who, mission_id).plan_json, "application/json", f"{mission_id}.plan"
        )

    @app.get("/api/missions/{mission_id}/flight_plan.json", tags=["downloads"])
    def flight_plan(who: Who, mission_id: MissionId) -> Response:
        body = missions.calc_reply(who, mission_id).flight_plan.model_dump_json(indent=1)
        return _download(body, "application/json", f"{mission_id}.flight_plan.json")

    @app.get("/api/missions/{mission_id}/measurement_plan.json", tags=["downloads"])
    def measurement_plan(who: Who, mission_id: MissionId) -> Response:
        body = missions.calc_reply(who, mission_id).measurement_plan.model_dump_json(indent=1)
        return _download(body, "application/json", f"{mission_id}.measurement_plan.json")

    previews = PreviewRenderer()

    @app.get(
        "/api/missions/{mission_id}/waypoints/{waypoint_index}/preview.png",
        tags=["visualise"],
        response_class=Response,
        responses={200: {"content": {"image/png": {}}, "description": "the simulated sensor image"}},
    )
    def preview(
        who: Who,
        mission_id: MissionId,
        waypoint_index: Annotated[int, PathParam(ge=0, le=1_000_000)],
        sensor: Annotated[str | None, Query(min_length=1, max_length=128)] = None,
        width: Annotated[int, Query(ge=64, le=1280)] = 640,
        height: Annotated[int, Query(ge=48, le=960)] = 480,
    ) -> Response:
        """The simulated camera preview: what ``sensor`` (default: the one measuring there, else the first
        carried) sees from a waypoint of the flight plan, as the onboard controller renders it.

        404 when the mission has no flight plan yet or no such waypoint; 422 for a sensor its vehicle does
        not carry. ``X-MDS-Sensor`` and ``X-MDS-Tilt-Deg`` tell which sensor and gimbal tilt were used.
        """
        record = missions.get(who, mission_id)
        reply = missions.calc_reply(who, mission_id)
        shot = previews.render(
            mission_id,
            record.version,
            MissionSpec.model_validate(record.spec),
            reply.flight_plan,
            reply.measurement_plan,
            waypoint_index,
            sensor,
            width_px=width,
            height_px=height,
        )
        sensor_label = f"{shot.sensor.id} ({shot.sensor.kind})"
        headers = {
            # a header is ASCII: a sensor id in another script shows as "?" there, not as an error
            "X-MDS-Sensor": "".join(c if " " <= c <= "~" else "?" for c in sensor_label),
            "X-MDS-Tilt-Deg": f"{shot.tilt_deg:g}",
        }
        return Response(shot.png, media_type="image/png", headers=headers)

    @app.get("/api/missions/{mission_id}/live", tags=["visualise"])
    def live_position(who: Who, mission_id: MissionId) -> dict[str, Any]:
        """The latest reported position of the mission's vehicle (``position`` is null until one arrives)."""
        record = missions.get(who, mission_id)
        vehicle_id = str(record.spec["vehicle"]["id"])
        return {
            "vehicle_id": vehicle_id,
            "state": record.state.value,
            "position": live(vehicle_id) if live else None,
        }

    # -- pilots

    @app.get("/api/pilots", tags=["access"])
    def pilots(who: Who) -> list[dict[str, str]]:
        """The pilots a mission can be approved for (authors only)."""
        return missions.pilots(who)

    @app.get("/api/pilot/inbox", tags=["pilot"])
    def inbox(who: Who) -> dict[str, Any]:
        """The signed-in pilot's unacknowledged notifications."""
        return missions.inbox(who).model_dump(mode="json")

    @app.post("/api/pilot/inbox/{notification_id}/ack", status_code=204, tags=["pilot"])
    def ack(who: Who, notification_id: MissionId) -> Response:
        missions.acknowledge(who, notification_id)
        return Response(status_code=204)

    # -- pages

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC / "index.html")

    @app.get("/pilot", include_in_schema=False)
    def pilot_page() -> FileResponse:
        return FileResponse(STATIC / "pilot.html")

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = _document_errors(get_openapi(
                title=app.title, version=app.version, description=app.description, routes=app.routes))
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]

    @app.middleware("http")
    async def _allow(request: Request, call_next: Any) -> Response:
        """OPTIONS answers with the path's methods; a 405 says them too."""
        allowed = _methods_of(app, request.url.path) if request.url.path.startswith("/api") else set()
        if request.method == "OPTIONS" and allowed:
            return Response(status_code=204, headers={"Allow": ", ".join(sorted(allowed | {"OPTIONS"}))})
        response: Response = await call_next(request)
        if response.status_code == 405 and allowed:
            response.headers["Allow"] = ", ".join(sorted(allowed | {"OPTIONS"}))
        return response

    app.mount("/static", StaticFiles(directory=STATIC), name="static")
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)  # outermost: before anything reads the body
    return app


def _methods_of(app: FastAPI, path: str) -> set[str]:
    """The HTTP methods the API's routes have for ``path`` (empty: no such path)."""
    from starlette.routing import Match

    scope = {"type": "http", "path": path, "method": "GET", "root_path": ""}
    methods: set[str] = set()
    for route in app.routes:
        match, _ = route.matches(scope)
        route_methods = getattr(route, "methods", None)  # a mount has none
        if match is not Match.NONE and route_methods:
            methods |= set(route_methods)
    return methods


class WebServer:
    """uvicorn on its own thread; :meth:`close` stops it (the ``Handle`` of the bus adapter)."""

    def __init__(self, app: Any, host: str, port: int) -> None:
        config = uvicorn.Config(
            app, host=host, port=port, log_level="warning", lifespan="off", access_log=False
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, name="definition-web", daemon=True)
        self.host = host
        self.port = port

    def start(self, timeout_s: float = 10.0) -> "WebServer":
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise DeadlineError(f"the web server did not start on {self.host}:{self.port}", timeout_s)
            time.sleep(0.02)
        self.port = self._server.servers[0].sockets[0].getsockname()[1]
        _log.info("web HMI on http://%s:%d/", self.host, self.port)
        return self

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def close(self) -> None:
        self._server.should_exit = True
        self._thread.join(10.0)
