"""The station's still camera over PTP: session, capture and download (ISO 15740).

A capture is InitiateCapture, then the ObjectAdded event naming the new object, then
GetObjectInfo and GetObject (and DeleteObject when the camera's card should stay empty).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from types import TracebackType

from drivers.errors import DeviceError
from drivers.ptp.container import (
    DeviceInfo,
    EventCode,
    ObjectFormat,
    ObjectInfo,
    OperationCode,
    PtpError,
    PtpProtocolError,
    code_name,
    iso_date_time,
)
from drivers.ptp.session import PtpSession
from drivers.ptp.transport import PtpTimeout, PtpTransport, UsbTransport

REQUIRED_OPERATIONS = (
    OperationCode.OpenSession,
    OperationCode.CloseSession,
    OperationCode.GetObjectInfo,
    OperationCode.GetObject,
    OperationCode.InitiateCapture,
)
SIZE_UNKNOWN = 0xFFFFFFFF


@dataclass(frozen=True)
class CapturedImage:
    """A downloaded capture: the file's bytes as the camera wrote them, and its ObjectInfo."""

    data: bytes
    filename: str
    format_code: int
    width: int | None = None
    height: int | None = None
    captured: str | None = None  # the camera's own capture time (ISO 8601), if it gave one


class StillCamera:
    """A PTP still camera; ``open`` (or ``with``) checks it and opens the session."""

    def __init__(self, transport: PtpTransport, *, name: str = "still camera",
                 session_id: int = 1, delete_after_download: bool = False,
                 timeout_s: float = 5.0, busy_timeout_s: float = 10.0) -> None:
        self.name = name
        self.session_id = session_id
        self.delete_after_download = delete_after_download
        self.session = PtpSession(transport, timeout_s=timeout_s, busy_timeout_s=busy_timeout_s)
        self.device_info: DeviceInfo | None = None

    @classmethod
    def over_usb(cls, vendor_id: int, product_id: int, serial_number: str | None = None, *,
                 name: str = "still camera", **options: float | bool | int) -> StillCamera:
        """The configured USB camera; a missing device raises ``DeviceError`` naming it."""
        transport = UsbTransport(vendor_id, product_id, serial_number, name=name)
        return cls(transport, name=transport.label, **options)

    def open(self) -> DeviceInfo:
        """GetDeviceInfo, check the operations a capture needs, OpenSession."""
        info = DeviceInfo.unpack(self.session.request(OperationCode.GetDeviceInfo).data)
        missing = [code_name(OperationCode, op) for op in REQUIRED_OPERATIONS
                   if op not in info.operations_supported]
        if missing:
            raise DeviceError(self.name, f"{info.manufacturer} {info.model} does not support "
                                         f"{', '.join(missing)}")
        self.session.open_session(self.session_id)
        self.device_info = info
        return info

    def close(self) -> None:
        """CloseSession (when open) and release the transport."""
        try:
            if self.session.is_open:
                self.session.close_session()
        finally:
            self.session.transport.close()

    def __enter__(self) -> StillCamera:
        try:
            self.open()
        except BaseException:
            self.session.transport.close()
            raise
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if error is None:
            self.close()
            return
        with contextlib.suppress(PtpError, OSError):
            self.close()

    def capture(self, timeout_s: float = 30.0) -> CapturedImage:
        """Take one picture and download it; ``timeout_s`` bounds the wait for ObjectAdded."""
        while self.session.wait_event(0.0) is not None:
            pass
        started = self.session.request(OperationCode.InitiateCapture, (0, 0))
        handle, info = self._wait_for_image(started.transaction_id, timeout_s)
        data = self.session.request(OperationCode.GetObject, (handle,)).data
        if info.object_compressed_size not in (SIZE_UNKNOWN, len(data)):
            raise PtpProtocolError(f"GetObject: {info.filename} is {len(data)} bytes, its "
                                   f"ObjectInfo says {info.object_compressed_size}")
        if self.delete_after_download:
            self.session.request(OperationCode.DeleteObject, (handle,))
        return CapturedImage(data=data, filename=info.filename, format_code=info.object_format,
                             width=info.image_pix_width or None,
                             height=info.image_pix_height or None,
                             captured=iso_date_time(info.capture_date))

    def _wait_for_image(self, transaction_id: int, timeout_s: float) -> tuple[int, ObjectInfo]:
        """The handle and ObjectInfo of the first non-folder object the capture adds."""
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            event = self.session.wait_event(remaining)
            if event is None:
                continue
            params = event.params
            if event.code == EventCode.CaptureComplete and params[:1] == (transaction_id,):
                raise DeviceError(self.name, "capture completed without adding an image")
            if event.code != EventCode.ObjectAdded:
                continue
            if not params:
                raise PtpProtocolError("ObjectAdded event carries no object handle")
            info = ObjectInfo.unpack(
                self.session.request(OperationCode.GetObjectInfo, (params[0],)).data)
            if info.object_format != ObjectFormat.Association:
                return params[0], info
        raise PtpTimeout(f"{self.name}: no ObjectAdded event within {timeout_s:g} s "
                         f"of InitiateCapture")
