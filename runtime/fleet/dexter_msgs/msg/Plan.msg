# Commands to one robot, on /dexter/<mission>/<robot>/plan. A robot carries
# them out in order, on receipt.

string schema       # "dexter-fleet/1"; a robot drops any other version
string run          # the planner start they belong to (see Run.msg)
uint64 seq          # counts up from 1 per robot and run: a gap means some were lost
float64 time        # the planner's simulated seconds when they were sent
Command[] commands
