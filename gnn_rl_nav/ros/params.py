"""ROS parameter declarations of the nodes: one spec per parameter, one descriptor builder."""

from __future__ import annotations

from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: default (or the type of an array without default), text, range."""

    name: str
    default: object
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()


def describe(spec: ParamSpec, read_only: bool = False) -> ParameterDescriptor:
    """Build the ParameterDescriptor of one parameter (description with units, range, choices)."""
    text = spec.description
    if spec.choices:
        text += f" (one of: {', '.join(spec.choices)})"
    desc = ParameterDescriptor(name=spec.name, description=text, read_only=read_only)
    if spec.choices:
        desc.additional_constraints = f"one of: {', '.join(spec.choices)}"
    if isinstance(spec.default, float) and spec.low is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    elif isinstance(spec.default, int) and not isinstance(spec.default, bool) \
            and spec.low is not None:
        desc.integer_range = [IntegerRange(
            from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return desc


# -- start-up checks of the command line (before and after rclpy.init) ----------------------
# Parameters rclpy declares on every node itself.
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def closest_name(name: str, names) -> str:
    """Return the declared name nearest to a misspelt one ('' when none is close)."""
    import difflib

    match = difflib.get_close_matches(name, list(names), n=1, cutoff=0.5)
    return match[0] if match else ''


def unknown_parameter_error(overrides, declared) -> str:
    """One line naming the first override that is not a declared parameter ('' if none)."""
    known = set(declared) | set(RCLPY_PARAMETERS)
    for name in sorted(overrides):
        if name not in known:
            near = closest_name(name, declared)
            hint = f"; did you mean '{near}'?" if near else ''
            return f"unknown parameter '{name}'{hint}"
    return ''


def ros_args(argv) -> list[str]:
    """Return the arguments within ``--ros-args`` ... ``--`` of ``argv``."""
    out, inside = [], False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--':
            inside = False
        elif inside:
            out.append(arg)
    return out


def _key_matches(key: str, fqn: str) -> bool:
    """Whether a params-file node key (``/**``, ``/*/navigator``, ``navigator``) names ``fqn``."""
    import fnmatch

    want = [t for t in fqn.split('/') if t]
    have = [t for t in key.split('/') if t]

    def match(i: int, j: int) -> bool:
        if i == len(have):
            return j == len(want)
        if have[i] == '**':
            return any(match(i + 1, k) for k in range(j, len(want) + 1))
        return j < len(want) and fnmatch.fnmatchcase(want[j], have[i]) and match(i + 1, j + 1)

    return match(0, 0)


def check_command_line(argv, node_name: str) -> str:
    """
    Find the mistakes rcl would report as a traceback (or not at all); '' when none.

    Checks the ``--ros-args`` part of ``argv``: each ``--params-file`` parses as YAML and has an
    entry whose key matches this node (``/**``, ``/ns/node_name``, ...), a ``__ns`` / ``__node``
    remap is a valid name, and every other remap is ``from:=to`` with valid topic names.
    """
    from rclpy.validate_full_topic_name import validate_full_topic_name
    from rclpy.validate_namespace import validate_namespace
    from rclpy.validate_node_name import validate_node_name
    from rclpy.validate_topic_name import validate_topic_name
    import yaml

    args = ros_args(argv)
    namespace, name, files = '/', node_name, []
    for flag, value in zip(args, args[1:], strict=False):
        if flag in ('-r', '--remap'):
            rule = value.split(':', 1)[1] if value.count(':=') and value.find(':') < \
                value.find(':=') else value
            src, sep, dst = rule.partition(':=')
            if not sep or not src or not dst:
                return f"bad remap '{value}': expected from:=to"
            try:
                if src == '__ns':
                    validate_namespace(dst)
                    namespace = dst
                elif src in ('__node', '__name'):
                    validate_node_name(dst)
                    name = dst
                else:
                    for topic in (src, dst):
                        (validate_full_topic_name if topic.startswith('/')
                         else validate_topic_name)(topic)
            except Exception as exc:  # rclpy's Invalid*Exception  # noqa: BLE001
                return f"bad remap '{value}': {str(exc).splitlines()[0].rstrip(': ')}"
        elif flag == '--params-file':
            files.append(value)
    fqn = namespace.rstrip('/') + '/' + name
    for path in files:
        try:
            with open(path, encoding='utf-8') as f:
                data = yaml.safe_load(f)
        except OSError as exc:
            return f'params file {path}: {exc.strerror}'
        except yaml.YAMLError as exc:
            mark = getattr(exc, 'problem_mark', None)
            where = f' line {mark.line + 1}' if mark is not None else ''
            problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
            return f'params file {path}:{where}: YAML syntax error: {problem}'
        if not isinstance(data, dict):
            return f'params file {path}: expected node keys with ros__parameters, got none'
        if not any(isinstance(k, str) and _key_matches(k, fqn) for k in data):
            keys = ', '.join(repr(k) for k in data) or 'none'
            return (f'params file {path} has no entry for this node ({fqn}); its keys: {keys} '
                    "(use '/**' for every namespace)")
    return ''
