"""QoS profiles as stored in rosbag2 metadata (rosbags' ``Qos``), without rclpy."""
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

#: rosbag2 stores "infinite" durations as the largest signed 32-bit seconds + 999999999 ns.
_INFINITE = QosTime(sec=2147483647, nsec=4294967295)
#: Depth of the KEEP_LAST history used when a profile gives none (rclpy's common default).
DEFAULT_DEPTH = 10


def make_qos(reliable: bool = True, transient_local: bool = False,
             depth: int = DEFAULT_DEPTH) -> Qos:
    """Make a rosbag2 ``offered_qos_profiles`` entry.

    Args:
        reliable: RELIABLE (True) or BEST_EFFORT (False) reliability.
        transient_local: TRANSIENT_LOCAL (latched) or VOLATILE durability.
        depth: KEEP_LAST history depth [messages].
    """
    return Qos(history=QosHistory.KEEP_LAST, depth=int(depth),
               reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               durability=(QosDurability.TRANSIENT_LOCAL if transient_local
                           else QosDurability.VOLATILE),
               deadline=_INFINITE, lifespan=_INFINITE, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=_INFINITE, avoid_ros_namespace_conventions=False)


def is_transient_local(profiles) -> bool:
    """Return True when every profile of a connection offered TRANSIENT_LOCAL durability."""
    profiles = list(profiles or ())
    return bool(profiles) and all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)


def is_best_effort(profiles) -> bool:
    """Return True when any profile of a connection offered BEST_EFFORT reliability."""
    return any(p.reliability == QosReliability.BEST_EFFORT for p in profiles or ())
