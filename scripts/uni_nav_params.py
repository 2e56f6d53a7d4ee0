"""Private parameters of the project's Python nodes, checked like the C++ nodes' uni_nav::ParamReader does: unknown
keys (a misspelled parameter would silently keep its default) and wrong types are problems; the node then refuses
to start."""
import math
import sys

import rospy


def read_params(defaults):
    """(values, problems): every key of `defaults` from ~key (or its default), typed like the default."""
    values, problems = {}, []
    prefix = rospy.get_name().rstrip("/") + "/"
    for name in rospy.get_param_names():
        if name.startswith(prefix):
            key = name[len(prefix):].split("/")[0]
            if key not in defaults:
                problems.append("unknown parameter ~%s" % key)
    for key, default in defaults.items():
        v = rospy.get_param("~" + key, default)
        if isinstance(default, bool):
            if not isinstance(v, bool):
                problems.append("~%s must be true or false (got %r)" % (key, v))
                continue
        elif isinstance(default, float):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                problems.append("~%s must be a finite number (got %r)" % (key, v))
                continue
            v = float(v)
        elif isinstance(default, int):
            if isinstance(v, bool) or not isinstance(v, int):
                problems.append("~%s must be an integer (got %r)" % (key, v))
                continue
        elif isinstance(default, str) and not isinstance(v, str):
            problems.append("~%s must be a string (got %r)" % (key, v))
            continue
        values[key] = v
    return values, problems


def refuse_on_problems(problems):
    """Logs every parameter problem with rospy.logfatal and exits with status 1 if there is any (as the C++ nodes'
    uni_nav::reportParameterProblems)."""
    if not problems:
        return
    for pr in problems:
        rospy.logfatal("%s: %s", rospy.get_name(), pr)
    rospy.logfatal("%s: refusing to start (%d parameter problem(s))", rospy.get_name(), len(problems))
    sys.exit(1)
