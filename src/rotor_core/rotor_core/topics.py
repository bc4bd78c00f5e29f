"""Topic names, message types and QoS profiles of the rotor_msgs interfaces.

The ``.msg`` comments in ``rotor_msgs`` document the array layouts for people; tests check that
they agree with :mod:`rotor_core.channels`. Loads and commands are ``reliable``/``volatile`` with
``keep_last``: every step must arrive. Loads keep 100 steps (0.16 s of rotor time) so that a
recorder that lags the lockstep loop loses nothing; commands keep 10 (a late command is useless).
The rotor state is ``transient_local`` with depth 1 so that late joiners (a controller started
after the simulator, a bag player) receive the operating point once.
"""

from __future__ import annotations

from dataclasses import dataclass

from .channels import NUM_COMPONENTS

NAMESPACE = "/rotor"
TOPIC_BLADE_LOADS = f"{NAMESPACE}/blade_loads"
TOPIC_HUB_LOADS = f"{NAMESPACE}/hub_loads"
TOPIC_FLAP_COMMAND = f"{NAMESPACE}/flap_command"
TOPIC_STATE = f"{NAMESPACE}/state"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_CLOCK = "/clock"
TOPIC_LOCKSTEP_ACK = f"{NAMESPACE}/lockstep_ack"
"""RotorPhase of the last step a lockstep participant has processed (ident_node's online mode:
sim_node ``await_ack`` waits for it, so that a hot swap lands at a chosen step)."""

MSG_TYPES: dict[str, str] = {
    "RotorPhase": "rotor_msgs/msg/RotorPhase",
    "BladeLoads": "rotor_msgs/msg/BladeLoads",
    "HubLoads": "rotor_msgs/msg/HubLoads",
    "FlapCommand": "rotor_msgs/msg/FlapCommand",
    "RotorState": "rotor_msgs/msg/RotorState",
}

TOPIC_TYPES: dict[str, str] = {
    TOPIC_BLADE_LOADS: MSG_TYPES["BladeLoads"],
    TOPIC_HUB_LOADS: MSG_TYPES["HubLoads"],
    TOPIC_FLAP_COMMAND: MSG_TYPES["FlapCommand"],
    TOPIC_STATE: MSG_TYPES["RotorState"],
}


@dataclass(frozen=True)
class TopicQos:
    """QoS of a topic, in rclpy/rosbag2 vocabulary.

    Attributes
    ----------
    reliability : {"reliable", "best_effort"}
    durability : {"volatile", "transient_local"}
    depth : int
        History depth of ``keep_last``.
    """

    reliability: str
    durability: str
    depth: int


TOPIC_QOS: dict[str, TopicQos] = {
    TOPIC_BLADE_LOADS: TopicQos("reliable", "volatile", 100),
    TOPIC_HUB_LOADS: TopicQos("reliable", "volatile", 100),
    TOPIC_FLAP_COMMAND: TopicQos("reliable", "volatile", 10),
    TOPIC_STATE: TopicQos("reliable", "transient_local", 1),
    TOPIC_LOCKSTEP_ACK: TopicQos("reliable", "volatile", 10),
}


def expected_length(field: str, *, samples_per_step: int = 1, num_blades: int = 1) -> int:
    """Return the required length of a flat array field of the rotor messages.

    Parameters
    ----------
    field : {"BladeLoads.loads", "BladeLoads.flap_angle", "HubLoads.loads", "FlapCommand.deflection"}
    samples_per_step, num_blades : int
        L and Nb of the message.
    """
    lengths = {
        "BladeLoads.loads": samples_per_step * num_blades * NUM_COMPONENTS,
        "BladeLoads.flap_angle": num_blades,
        "HubLoads.loads": samples_per_step * NUM_COMPONENTS,
        "FlapCommand.deflection": num_blades,
    }
    try:
        return lengths[field]
    except KeyError:
        raise ValueError(f"unknown array field {field!r}; expected one of {sorted(lengths)}") from None
