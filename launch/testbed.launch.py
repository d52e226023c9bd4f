"""The delayed loop of ``ncs-testbed run`` as a ROS 2 launch file (four processes).

    ros2 launch ncs_testbed testbed.launch.py kp:=0.3 ki:=1.0 delay_feedback:=0.02

Topology (all names relative, so ``__ns`` and remappings apply)::

    dc_motor_sim -- motor/state --> feedback (tau_B) --> controller/measurement --> pi_controller
         ^                                                                              |
    motor/command <-- feedforward (tau_F) <-- controller/command <----------------------+

The node names, topics and parameter values are those that ``ncs-testbed run`` passes with its
default options (``ncs_testbed/ros/launcher.py``, ``LoopSpec.nodes()``). One difference: the
launcher starts the controller with ``setpoint`` 0 and publishes the step (``--setpoint``,
default 10 rad/s) on ``controller/setpoint`` once the loop runs; here the ``setpoint`` argument
is the controller's reference from its start. For a step like the launcher's, launch with
``setpoint:=0.0`` and publish the step yourself::

    ros2 topic pub --once /controller/setpoint std_msgs/msg/Float64 "{data: 10.0}"

``time_mode:=lockstep`` runs the loop in simulated time (every node with ``use_sim_time``, the
relays told their message type, and a fifth process, the time owner ``lockstep_clock``, which
ends the run after ``duration`` simulated seconds), as ``ncs-testbed run --time-mode lockstep``
does without its recorder.

``namespace:=NS`` puts every node (the time owner too) under ``/NS``, as ``ncs-testbed run
--namespace NS`` does; the enumerated arguments declare their choices, so ``ros2 launch``
refuses a misspelt one before any node starts.

``kp``, ``ki`` and ``setpoint`` left empty are the motor's defaults, as in ``ncs-testbed run``
(``ncs_testbed.spec.motor_defaults``: document 000's for ``ayasun``, from the nameplate for a
lab motor). ``load_scenario:=load_in_steady_state`` (or ``no_load``, ``load_at_start``, ``2.1``
… ``2.3``: document 003 §3.6 item 2) gives the motor its ``load_torque``, with ``load_on``,
``load_off`` (s), ``load_fraction`` (I_S/I_load) and ``load_torque`` (N·m) as the ``--load-*``
options of ``ncs-testbed run``; the params file's ``load_scenario`` section works the same way.
Here the times count from the motor's start (there is no separate set-point step), and the
defaults derived from the duration use the ``duration`` argument. The scenario is turned into
the schedule by ``ncs_testbed.spec``, the same code as the run's, imported when the launch
description is evaluated (the package is installed next to this file).
"""

# `launch.launch_description` rather than `from launch import ...`: ruff would take the bare
# `launch` for this project's launch/ folder (first party) and sort it apart.
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.launch_description import LaunchDescription
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

PACKAGE = "ncs_testbed"

# Launch arguments: name -> (default, description). Defaults are those of `ncs-testbed run`.
ARGUMENTS = {
    "kp": ("", "proportional gain, V per rad/s (empty: the motor's default; ayasun 0.3)"),
    "ki": ("", "integral gain, V per rad (empty: the motor's default; ayasun 1.0)"),
    "setpoint": ("", "speed reference from the start, rad/s (empty: the motor's; ayasun 10)"),
    "delay_feedback": ("0.0", "constant delay tau_B of the feedback relay, s"),
    "delay_feedforward": ("0.0", "constant delay tau_F of the feedforward relay, s"),
    "params_file": ("", "ROS 2 parameters YAML given to every node (empty: none)"),
    "time_mode": ("wall", "wall (real time) or lockstep (sim time, with the time owner)"),
    "duration": ("10.0", "lockstep: simulated length of the run, s"),
    "namespace": ("", "ROS namespace of every node (empty: the root)"),
    "motor": ("ayasun", "motor preset"),
    "integrator": ("backward", "discrete integrator of the PI law"),
    "feedback_delay_model": ("constant", "delay model of the feedback relay"),
    "feedforward_delay_model": ("constant", "delay model of the feedforward relay"),
    "feedback_loss_model": ("none", "loss model of the feedback relay"),
    "feedforward_loss_model": ("none", "loss model of the feedforward relay"),
    "feedback_order": ("fifo", "release order of the feedback relay"),
    "feedforward_order": ("fifo", "release order of the feedforward relay"),
    "load_scenario": ("", "document 003 load scenario (empty: none, or the params file's)"),
    "load_on": ("", "load switch-on time, s from the start (empty: the scenario's default)"),
    "load_off": ("", "load switch-off time, s (empty: the scenario's default)"),
    "load_fraction": ("", "I_S / I_load of a lab motor (empty: 1, the rated load)"),
    "load_torque": ("", "load torque while on, N·m, instead of load_fraction (ayasun needs it)"),
}
# The values an enumerated argument may take: the cores' own tuples (a test checks them against
# pi_controller.law.INTEGRATORS, delay_relay.models.DELAY_KINDS and the others), written out as
# literals, because a launch file should not import the node packages.
_DELAY_KINDS = ("constant", "uniform", "normal", "shifted_exponential", "trace")
_LOSS_KINDS = ("none", "bernoulli", "gilbert_elliott")
_ORDERS = ("fifo", "reorder", "drop_stale")
_MOTORS = ("ayasun", "lab-1", "lab-2", "lab-3", "lab-4", "lab-5", "lab-6", "lab-7", "lab-8",
           "lab-9", "lab-10", "lab-11", "lab-12")  # fmt: skip
# ncs_testbed.spec.LOAD_SCENARIO_NAMES, and "" for none.
_LOAD_SCENARIOS = ("", "no_load", "load_at_start", "load_in_steady_state", "2.1", "2.2", "2.3")
CHOICES = {
    "time_mode": ("wall", "lockstep"),
    "load_scenario": _LOAD_SCENARIOS,
    "motor": _MOTORS,
    "integrator": ("forward", "backward", "tustin"),
    "feedback_delay_model": _DELAY_KINDS,
    "feedforward_delay_model": _DELAY_KINDS,
    "feedback_loss_model": _LOSS_KINDS,
    "feedforward_loss_model": _LOSS_KINDS,
    "feedback_order": _ORDERS,
    "feedforward_order": _ORDERS,
}
NAMES = ("dc_motor_sim", "pi_controller", "feedback", "feedforward")

# What the launcher passes besides the arguments above (LoopSpec and RelaySpec defaults).
# Not passed: v_max, whose node default is the preset's rated voltage, and the controller's
# setpoint_limit and speed_limit, left at their defaults (the ayasun preset's, wider than
# those of every lab motor; ncs-testbed run passes the run's preset's).
DIAGNOSTICS_PERIOD = 0.5
MOTOR = {
    "motor": "ayasun",
    "rate_hz": 1000.0,
    "command_timeout": 0.5,
    "omega_trip": 1000.0,  # the node's own default is 0 (off); the launcher arms the trip
    "noise_std": 0.0,
    "seed": 0,
    "diagnostics_period": DIAGNOSTICS_PERIOD,
}
CONTROLLER = {"integrator": "backward", "diagnostics_period": DIAGNOSTICS_PERIOD}
# Every channel parameter of a relay except `delay` and `seed`, which differ per relay.
CHANNEL = {
    "delay_model": "constant",
    "delay_low": 0.0,
    "delay_high": 0.0,
    "delay_mean": 0.0,
    "delay_std": 0.0,
    "delay_min": 0.0,
    "trace_file": "",
    "loss_model": "none",
    "loss_p": 0.0,
    "ge_p_good_to_bad": 0.0,
    "ge_p_bad_to_good": 1.0,
    "ge_loss_good": 0.0,
    "ge_loss_bad": 1.0,
    "order": "fifo",
    "statistics_period": DIAGNOSTICS_PERIOD,
}


def _double(name: str) -> ParameterValue:
    """A launch argument as a DOUBLE parameter (`kp:=1` becomes 1.0, not an INTEGER)."""
    return ParameterValue(LaunchConfiguration(name), value_type=float)


def _relay(name: str, input_topic: str, output_topic: str, delay: str, seed: int, common: list):
    return Node(
        package=PACKAGE,
        executable="delay_relay",
        name=name,
        namespace=LaunchConfiguration("namespace"),
        output="screen",
        parameters=[
            {
                **CHANNEL,
                "delay_model": LaunchConfiguration(f"{name}_delay_model"),
                "loss_model": LaunchConfiguration(f"{name}_loss_model"),
                "order": LaunchConfiguration(f"{name}_order"),
                "delay": _double(delay),
                "seed": seed,
                "input_topic": input_topic,
                "output_topic": output_topic,
            },
            *common,
        ],
    )


def _number(context, name: str) -> float | None:
    """A numeric launch argument, None when empty."""
    text = LaunchConfiguration(name).perform(context).strip()
    if not text:
        return None
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"launch argument {name}:={text!r} is not a number") from None


def _motor_settings(context, params_file: str) -> tuple[dict, dict]:
    """The motor's load_torque (if any) and the controller's kp, ki and setpoint."""
    # The run's own code, so that the launch file and ncs-testbed run agree to the bit.
    from ncs_testbed.load_spec import LoadScenario, motor_defaults
    from ncs_testbed.spec import LoopSpec

    motor = LaunchConfiguration("motor").perform(context)
    name = LaunchConfiguration("load_scenario").perform(context)
    fields = ("t_on", "t_off", "fraction", "torque")
    values = [_number(context, f"load_{k}") for k in ("on", "off", "fraction", "torque")]
    if not name and any(v is not None for v in values):
        raise ValueError("load_on, load_off, load_fraction and load_torque need load_scenario")
    scenario = LoadScenario(name, **dict(zip(fields, values, strict=True))) if name else None
    spec = LoopSpec(
        motor=motor,
        duration=_number(context, "duration") or 0.0,
        params_file=params_file or None,
        load=scenario,
    )
    steps = spec.load_schedule().to_flat()
    defaults = motor_defaults(motor)
    gains = {k: _number(context, k) for k in ("kp", "ki", "setpoint")}
    controller = {k: defaults[k] if v is None else v for k, v in gains.items()}
    return ({"load_torque": steps} if steps else {}), controller


def _nodes(context):
    # The params file comes last, as in the launcher (--params-file after the -p values): the
    # later source wins, so the file's values take precedence over the launch arguments
    # (keys: the node names, or /**).
    params_file = LaunchConfiguration("params_file").perform(context)
    load, gains = _motor_settings(context, params_file)
    lockstep = LaunchConfiguration("time_mode").perform(context) == "lockstep"
    mode = {"use_sim_time": True, "time_mode": "lockstep"} if lockstep else {}
    common = [mode, *([params_file] if params_file else [])]
    relay_common = common
    if lockstep:  # nothing is discovered while sim time stands still
        relay_common = [{"message_type": "sensor_msgs/msg/JointState"}, *common]
    owner = []
    if lockstep:
        owner = [
            Node(
                package=PACKAGE,
                executable="lockstep_clock",
                name="lockstep_clock",
                namespace=LaunchConfiguration("namespace"),
                output="screen",
                # Relative names: the time owner resolves them in its (the loop's) namespace.
                parameters=[{"participants": list(NAMES), "duration": _double("duration")}],
            )
        ]
    return [
        *owner,
        Node(
            package=PACKAGE,
            executable="dc_motor_sim",
            name="dc_motor_sim",
            namespace=LaunchConfiguration("namespace"),
            output="screen",
            parameters=[{**MOTOR, "motor": LaunchConfiguration("motor"), **load}, *common],
        ),
        Node(
            package=PACKAGE,
            executable="pi_controller",
            name="pi_controller",
            namespace=LaunchConfiguration("namespace"),
            output="screen",
            parameters=[
                {**CONTROLLER, "integrator": LaunchConfiguration("integrator"), **gains},
                *common,
            ],
        ),
        # Relay seeds 0 and 1: the launcher's `--seed S` gives 2S and 2S + 1.
        _relay(
            "feedback", "motor/state", "controller/measurement", "delay_feedback", 0, relay_common
        ),
        _relay(
            "feedforward",
            "controller/command",
            "motor/command",
            "delay_feedforward",
            1,
            relay_common,
        ),
    ]


def generate_launch_description():
    return LaunchDescription(
        [
            *(
                DeclareLaunchArgument(
                    name,
                    default_value=default,
                    description=text,
                    **({"choices": list(CHOICES[name])} if name in CHOICES else {}),
                )
                for name, (default, text) in ARGUMENTS.items()
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
