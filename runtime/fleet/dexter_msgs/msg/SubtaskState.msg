# Where one subtask of a robot stands.

uint8 RUNNING=0
uint8 DONE=1
uint8 FAILED=2

string name         # the subtask's name, as in Command.subtask
uint8 state
float64 delay       # seconds it runs behind its expected end (0 when on time)
