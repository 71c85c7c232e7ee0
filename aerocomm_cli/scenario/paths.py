"""A flying node's path: along x, a segment, waypoints or a loiter circle, and the union that
tells them apart by their keys. Coordinates [m] are ``[x, y, z]``, z the altitude."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import ConfigDict, Discriminator, Field, Tag, field_validator, model_validator

from aerocomm_cli.scenario.fields import Angle, Length, Point, PositiveLength, PositiveNumber, _Model


class AlongTrackPath(_Model):
    """A straight path parallel to x, at the node's ``lateral`` (y) and ``altitude`` (z)."""

    start: Length = Field(description="x at t = 0 [m]")
    end: Length = Field(description="x at t = T [m]")

    @model_validator(mode="after")
    def _not_empty(self) -> AlongTrackPath:
        if self.start == self.end:
            raise ValueError("path.start equals path.end: the path has zero length")
        return self


class SegmentPath(_Model):
    """A straight segment in 3-D, in any direction."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    from_: Point = Field(alias="from", description="[x, y, z] at t = 0 [m]")
    to: Point = Field(description="[x, y, z] at t = T [m]")

    @model_validator(mode="after")
    def _not_empty(self) -> SegmentPath:
        if tuple(self.from_) == tuple(self.to):
            raise ValueError("path.from equals path.to: the path has zero length")
        return self


class WaypointsPath(_Model):
    """A polyline flown in order."""

    waypoints: list[Point] = Field(min_length=2, description="at least two points [x, y, z] [m]; no point "
                                   "right after itself (a path may come back to a point, as a loiter does)")

    @field_validator("waypoints")
    @classmethod
    def _no_zero_length_leg(cls, waypoints: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
        for index in range(1, len(waypoints)):
            if tuple(waypoints[index]) == tuple(waypoints[index - 1]):
                raise ValueError(f"waypoint {index} repeats waypoint {index - 1} ({list(waypoints[index])}): "
                                 "a leg of zero length")
        return waypoints


class Circle(_Model):
    """A loiter circle at constant altitude."""

    center: tuple[Length, Length] = Field(description="[x, y] of the centre [m]")
    radius: PositiveLength = Field(description="[m]")
    altitude: Length = Field(description="z [m]")
    start_angle: Angle = Field(0.0, description="where it starts: center + radius (cos a, sin a) [rad]")
    turns: PositiveNumber = Field(1.0, description="how many times round (fractions allowed) [-]")
    direction: Literal["ccw", "cw"] = Field("ccw", description="counter-clockwise or clockwise, seen from above")


class CirclePath(_Model):
    """A loiter circle."""

    circle: Circle = Field(description="the circle: center, radius, altitude, start_angle, turns, direction")


def _path_kind(value: object) -> str:
    """Which path form a mapping describes (by its keys), or a model is (when serializing)."""
    for tag, model in PATH_TAG_MODELS.items():
        if type(value) is model:
            return tag
    keys = set(value) if isinstance(value, dict) else set()
    for key, tag in (("circle", "circle-path"), ("waypoints", "waypoints-path"), ("from", "segment-path"),
                     ("to", "segment-path")):
        if key in keys:
            return tag
    return "along-track-path"


PATH_TAG_MODELS = {"along-track-path": AlongTrackPath, "segment-path": SegmentPath, "waypoints-path": WaypointsPath,
                   "circle-path": CirclePath}
"""Union tags of path forms -> their models (tags must differ from field names: they appear in error locations)."""

PathSpec = Annotated[
    Annotated[AlongTrackPath, Tag("along-track-path")] | Annotated[SegmentPath, Tag("segment-path")]
    | Annotated[WaypointsPath, Tag("waypoints-path")] | Annotated[CirclePath, Tag("circle-path")],
    Discriminator(_path_kind),
]
"""``{start, end}``, ``{from, to}``, ``{waypoints}`` or ``{circle}``."""
