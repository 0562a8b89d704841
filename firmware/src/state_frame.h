/* The State frame (docs/protocol.md, docs/architecture.md "Resuming after
 * lost frames"): every PODA_STATE_EVERY ticks, right after that tick's
 * frame, the estimator's whole state and the six-position calibration's
 * accumulators, so that a host that lost frames (a Wi-Fi bridge, a noisy
 * cable) loads its reference from it and checks on, bit for bit, from the
 * next tick instead of stopping until the next boot.
 *
 * What goes in: every est_state_t field except the memo tables (est_memo_t:
 * results the covariance and the configuration determine, the same f32
 * values as recomputing them, so a reference that starts with empty memos
 * computes the same bits), the calib6_t accumulators, and a CRC-16 of the
 * configuration in use (config_to_wire, effective_seq / source /
 * lidar_bias_source zero) so the host knows it resumes with the right one.
 * harness/reference/src/state_frame.rs mirrors this file field for field.
 *
 * PODA_STATE_EVERY: ticks between two State frames, a compile-time
 * constant (make EXTRA_CFLAGS=-DPODA_STATE_EVERY=N; 0: no State frames).
 * The default, 2, keeps a line that loses one frame in 50 checked on at
 * least 95 % of the ticks it delivers (a gap costs at most one received
 * tick unchecked). */
#ifndef STATE_FRAME_H
#define STATE_FRAME_H
#include "estimator/estimator.h"
#include "poda_proto.h"
#include <stdint.h>

#ifndef PODA_STATE_EVERY
#if TICK_HZ > 100
/* 250 Hz: a tick frame already takes about 40 % of the 1 Mbaud line, and
 * a State frame every 2 ticks would fill it: 10 a second, as at 10 Hz
 * every 2. */
#define PODA_STATE_EVERY 25u
#else
#define PODA_STATE_EVERY 2u
#endif
#endif

/* The State frame's body for the state after tick seq. */
void state_frame_fill(uint32_t seq, const est_state_t *s, const est_config_t *c, const calib6_t *cal,
                      poda_state_t *w);
/* The configuration changed: the next State frame computes its CRC anew. */
void state_frame_config_changed(void);
/* Called once per tick after the tick frame: sends the State frame when
 * tick seq ends a period of PODA_STATE_EVERY ticks. The frame is larger
 * than the room the tick frame leaves in the transmit buffer, so this
 * waits for the UART (about 2 ms at 1 Mbaud) after the step, whose cycles
 * are counted before; that wait is not the tick frame's TX_STALL. */
void state_frame_after_tick(uint32_t seq, const est_state_t *s, const est_config_t *c, const calib6_t *cal);
#endif
