"""Health and timing reports -> diagnostic_msgs/DiagnosticArray (``/diagnostics``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from msg_adapters.common import make_header
from msg_adapters.factory import MessageFactory

OK, WARN, ERROR, STALE = 0, 1, 2, 3  # diagnostic_msgs/DiagnosticStatus levels


@dataclass
class Health:
    """One component's status: level (OK / WARN / ERROR / STALE), a one-line message, key/value details."""

    name: str
    level: int = OK
    message: str = "ok"
    values: dict[str, str] = field(default_factory=dict)
    hardware_id: str = "vtt_ros"


def health_to_diagnostics(reports: list[Health], stamp_ns: int, factory: MessageFactory) -> Any:
    """Build a DiagnosticArray with one DiagnosticStatus per report (values as KeyValue strings)."""
    statuses = []
    for report in reports:
        values = [factory.new("diagnostic_msgs/msg/KeyValue", key=str(k), value=str(v))
                  for k, v in report.values.items()]
        statuses.append(factory.new("diagnostic_msgs/msg/DiagnosticStatus", level=int(report.level),
                                    name=report.name, message=report.message, hardware_id=report.hardware_id,
                                    values=values))
    return factory.new("diagnostic_msgs/msg/DiagnosticArray", header=make_header(factory, stamp_ns, ""),
                       status=statuses)


def diagnostics_to_health(msg: Any) -> list[Health]:
    """DiagnosticArray -> list of Health (levels as ints for either message flavour)."""
    out = []
    for status in msg.status:
        level = status.level[0] if isinstance(status.level, (bytes, bytearray)) else int(status.level)
        out.append(Health(status.name, level, status.message, {kv.key: kv.value for kv in status.values},
                          status.hardware_id))
    return out
