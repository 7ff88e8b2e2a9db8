# The planner's announcement of a run, on /dexter/run every half second. A
# robot joins the run that lists it (by publishing its status on this run);
# a new run id means the planner restarted.

string schema       # "dexter-fleet/1"
string run          # unique per planner start
string mission      # names the per-robot topics: /dexter/<mission>/<robot>/...
string[] robots
float64 pace        # simulated seconds per wall-clock second
uint64 started_ms   # Unix milliseconds of simulated time 0; 0 while robots join
string scenario_json  # the world each robot's own simulator starts from (dexter-scenario/1)
bool ended          # the run is over: robots stop and wait for the next
