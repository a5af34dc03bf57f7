/* The reference player (player.c): the ModelDesc hooks load/unload/play of the
 * TrajectoryReference FMU.  p = {v_ahead, a_ahead} (samples, the look-ahead of Section 3.3). */
#ifndef CONTOURING_PLAYER_H
#define CONTOURING_PLAYER_H

#include <stddef.h>

/* The table at `path` played with the look-ahead p; NULL with a one-line message. */
void *player_load(const char *path, const double *p, char *msg, size_t msglen);
void player_unload(void *data);
/* The outputs (q_ref.x, q_ref.y, v_ref.x, v_ref.y, a_ref.x, a_ref.y) of a step at t. */
void player_play(const void *data, double t, double *y);

#endif
