"""Detach the Fast DDS participant's listener, with a bounded wait, before the node is destroyed.

rmw_fastrtps deletes a context's participant (in ``rcl_node_fini`` of its last node) after
``DomainParticipant::set_listener(nullptr)``, which waits until no discovery callback of the
participant runs, with no time limit. Fast DDS 2.14 (Jazzy) turns "no time limit" into the
steady clock's largest time point and waits on a condition variable whose libstdc++ clock is the
system clock; converting the one to the other overflows, so every wait times out at once and
``set_listener`` spins, holding the mutex the running callback needs to finish (its guard
decrements the count under that mutex). A callback in progress at that moment (a peer's
participant or endpoint leaving, as at the end of every run when all nodes exit together) can
then starve for minutes: the stuck teardowns of issue 23 (gdb: the main thread in
``set_listener`` / ``clock_gettime``, a ``dds.udp`` receive thread in ``onParticipantDiscovery``
waiting for the mutex). With a finite timeout the same call waits properly and the callback
finishes, and once the listener is detached rmw's own call returns at once.

:func:`detach_listener` makes that finite call through rmw_fastrtps_cpp's public
``get_domain_participant`` (ctypes, on the libraries rclpy has loaded); with another RMW or
where a symbol is missing it does nothing.
"""

from __future__ import annotations

import ctypes
import os
from typing import Any

#: s to wait for a discovery callback in progress (they take microseconds).
LISTENER_TIMEOUT = 5
RMW = "rmw_fastrtps_cpp"
#: rmw_fastrtps_cpp::get_domain_participant(rmw_node_t *)
_GET_PARTICIPANT = "_ZN16rmw_fastrtps_cpp22get_domain_participantEP10rmw_node_s"
#: eprosima::fastdds::dds::DomainParticipant::set_listener(DomainParticipantListener *,
#: std::chrono::seconds) (Fast DDS 2.x)
_SET_LISTENER = (
    "_ZN8eprosima7fastdds3dds17DomainParticipant12set_listenerEPNS1_"
    "25DomainParticipantListenerENSt6chrono8durationIlSt5ratioILl1ELl1EEEE"
)
_LIBRARIES = ("librcl.so", "librmw_fastrtps_cpp.so", "libfastrtps.so.2.14")


def _loaded(name: str) -> ctypes.CDLL | None:
    """The already loaded library ``name``, or None (never loads one)."""
    try:
        return ctypes.CDLL(name, mode=os.RTLD_NOLOAD | os.RTLD_LOCAL)
    except OSError:
        return None


def _functions() -> tuple[Any, Any, Any] | None:
    libs = [_loaded(name) for name in _LIBRARIES]
    if any(lib is None for lib in libs):
        return None
    rcl, rmw, fastdds = libs
    try:
        rmw_handle = rcl.rcl_node_get_rmw_handle
        get_participant = getattr(rmw, _GET_PARTICIPANT)
        set_listener = getattr(fastdds, _SET_LISTENER)
    except AttributeError:
        return None
    rmw_handle.argtypes, rmw_handle.restype = [ctypes.c_void_p], ctypes.c_void_p
    get_participant.argtypes, get_participant.restype = [ctypes.c_void_p], ctypes.c_void_p
    # (this, listener, std::chrono::seconds passed by value as its count) -> ReturnCode_t
    set_listener.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long]
    set_listener.restype = ctypes.c_uint32
    return rmw_handle, get_participant, set_listener


def detach_listener(node: Any, timeout: int = LISTENER_TIMEOUT) -> bool | None:
    """Detach the listener of ``node``'s Fast DDS participant, waiting at most ``timeout`` s for
    a discovery callback in progress; True when detached, False when the wait timed out, None
    when not applicable (another RMW, the symbols not found, the node already destroyed).

    Call it when the node's work is done, right before ``destroy_node``: the node's graph
    queries (``get_node_names``) stop following discovery from here on.
    """
    from rclpy.exceptions import InvalidHandle
    from rclpy.utilities import get_rmw_implementation_identifier

    if get_rmw_implementation_identifier() != RMW:
        return None
    functions = _functions()
    if functions is None:
        return None
    rmw_handle, get_participant, set_listener = functions
    try:
        with node.handle:  # keeps the rcl node alive for the call
            rmw_node = rmw_handle(node.handle.pointer)
            participant = get_participant(rmw_node) if rmw_node else None
            if not participant:
                return None
            return set_listener(participant, None, int(timeout)) == 0  # RETCODE_OK
    except InvalidHandle:  # already destroyed: nothing to detach
        return None
