/* A fixed-rate control loop around an exported controller, for a host: every period it
 * reads one observation (37 floats, binary) from stdin, decides, and writes the four rotor
 * commands (4 floats) to stdout; a byte 'R' before an observation starts a new episode.
 * `python -m controllers.export.example DIR` builds it and feeds it from the env. On a
 * flight controller the same three calls sit in the firmware's control task (docs: Export). */
#define _POSIX_C_SOURCE 200112L
#include <stdio.h>
#include <time.h>

#include "CONTROLLER.h"

#define PERIOD_NS 10000000L /* 100 Hz, the env's control period */

int main(int argc, char **argv) {
    int paced = argc > 1 && argv[1][0] == 'p'; /* hold the period in wall time */
    CONTROLLER_state state;
    CONTROLLER_real obs[CONTROLLER_OBS_DIM], action[4];
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    CONTROLLER_reset(&state);
    for (;;) {
        int c = getchar();
        if (c == EOF) return 0;
        if (c == 'R') CONTROLLER_reset(&state);
        if (fread(obs, sizeof obs[0], CONTROLLER_OBS_DIM, stdin) != CONTROLLER_OBS_DIM) return 1;
        CONTROLLER_decide(obs, &state, action);
        if (fwrite(action, sizeof action[0], 4, stdout) != 4) return 1;
        fflush(stdout);
        if (paced) {
            next.tv_nsec += PERIOD_NS;
            if (next.tv_nsec >= 1000000000L) { next.tv_nsec -= 1000000000L; next.tv_sec++; }
            clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
        }
    }
}
