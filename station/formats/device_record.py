"""A device of the rig as it reported itself (drivers.device_identity), as kept in scan.json's
``devices`` and written into the bag and the restored TIFF."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class DeviceIdentity:
    """What a device says it is; an empty field is one it does not report."""

    make: str = ""
    model: str = ""
    serial: str = ""
    firmware: str = ""

    def as_dict(self) -> dict[str, str]:
        """The fields it reports."""
        return {name: value for name, value in asdict(self).items() if value}

    @classmethod
    def from_dict(cls, fields: dict[str, object]) -> DeviceIdentity:
        """From ``as_dict``'s form (unknown keys are left out)."""
        return cls(**{name: str(fields[name]) for name in ("make", "model", "serial",
                                                           "firmware") if fields.get(name)})

    def line(self) -> str:
        """One line: ``make model, serial S, firmware F``."""
        name = " ".join(part for part in (self.make, self.model) if part) or "unidentified"
        details = [f"serial {self.serial}" if self.serial else "",
                   f"firmware {self.firmware}" if self.firmware else ""]
        return ", ".join([name, *[d for d in details if d]])
