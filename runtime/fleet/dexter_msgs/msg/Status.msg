# One robot's report, on /dexter/<mission>/<robot>/status: sent when something
# changed and at least every half second. The planner counts a robot alive
# while its status topic has a publisher: a robot whose publisher goes (its
# process died, its link broke) is a robot failure.

string schema       # "dexter-fleet/1"
string run          # the run it reports on (see Run.msg)
string robot
string agent        # the process speaking for the robot, unique per start
float64 time        # the robot's simulated seconds
bool has_pose       # false before the run starts
float64 x
float64 y
SubtaskState[] subtasks    # what changed since the last report
Detection[] detections
bool failed         # the robot failed; it says so once, then withdraws
Refusal[] refused
