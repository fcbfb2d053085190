/* A C host of the Croquis session ABI (include/croquis.h), as a DCC
 * plugin would drive it: load a clip, redraw a wrist trajectory on 1000
 * pen moves, scrub 10000 frames, commit, undo/redo, check that bad calls
 * get their error codes, then load a second character whose right hand
 * holds the first one's left hand while that wrist is redrawn again
 * (croquis_commit_with_contacts). Writes a checksum of the scrubbed
 * poses and the matrices of a few frames to argv[2]; the Rust test that
 * compiles this file compares them with the Rust API's.
 *
 * Last, a line of action from pixel (X0, Y0) to (X1, Y1) (the head and a
 * toe as the framing camera sees them at frame 100, given by the test)
 * poses the first character while the second holds its hand
 * (croquis_pose_by_stroke).
 *
 * usage: scrub CLIP.bvh OUT.txt X0 Y0 X1 Y1 [PREVIEWS POSES]  (default 1000 10000) */

#include "croquis.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

enum { SAMPLES = 24 };

static const char *EDIT = "{\"controllers\": [\"LeftWrist\"], \"first\": 200, \"last\": 319}";

#define CHECK(call)                                                                  \
  do {                                                                               \
    CroquisStatus st_ = (call);                                                      \
    if (st_ != CROQUIS_OK) {                                                         \
      fprintf(stderr, "%s failed (%d): %s\n", #call, (int)st_, croquis_last_error()); \
      return 1;                                                                      \
    }                                                                                \
  } while (0)

/* A bad call must return `code` and leave a message. */
#define EXPECT(call, code)                                                         \
  do {                                                                             \
    CroquisStatus st_ = (call);                                                    \
    if (st_ != (code) || croquis_last_error()[0] == '\0') {                        \
      fprintf(stderr, "%s returned %d, expected %d (%s)\n", #call, (int)st_, (int)(code), \
              croquis_last_error());                                               \
      return 1;                                                                    \
    }                                                                              \
  } while (0)

/* Pen move `p`: a slanted stroke sliding across the screen. */
static void stroke(CroquisSample *s, int p) {
  for (int i = 0; i < SAMPLES; i++) {
    s[i].x = 560.0f + 9.0f * (float)i + (float)(p % 40);
    s[i].y = 260.0f + 4.0f * (float)i - 0.5f * (float)(p % 30);
    s[i].t = 0.05f * (float)i;
    s[i].frame = CROQUIS_NO_FRAME;
  }
}

static int write_frame(FILE *out, CroquisSession *s, uint32_t ch, float *world, size_t n,
                       const char *label, float frame) {
  CHECK(croquis_pose_at(s, ch, frame, world, 16 * n));
  fprintf(out, "%s %g", label, (double)frame);
  for (size_t j = 0; j < 16 * n; j++) fprintf(out, " %.9g", (double)world[j]);
  fprintf(out, "\n");
  return 0;
}

static int write_frames(FILE *out, CroquisSession *s, uint32_t ch, float *world, size_t n,
                        const char *label) {
  const float frames[3] = {200.0f, 260.0f, 319.0f};
  for (int f = 0; f < 3; f++) {
    if (write_frame(out, s, ch, world, n, label, frames[f])) return 1;
  }
  return 0;
}

int main(int argc, char **argv) {
  if (argc != 7 && argc != 9) {
    fprintf(stderr, "usage: scrub CLIP.bvh OUT.txt X0 Y0 X1 Y1 [PREVIEWS POSES]\n");
    return 2;
  }
  const float line_ends[4] = {(float)atof(argv[3]), (float)atof(argv[4]), (float)atof(argv[5]),
                              (float)atof(argv[6])};
  const int previews = argc == 9 ? atoi(argv[7]) : 1000;
  const int poses = argc == 9 ? atoi(argv[8]) : 10000;
  if (previews < 1 || poses < 0) return 2;
  CroquisSession *s = NULL;
  CHECK(croquis_session_new("cpu", &s));
  uint32_t ch = 0;
  CHECK(croquis_load_path(s, argv[1], 0, &ch));
  size_t n = 0;
  CHECK(croquis_controller_count(s, ch, &n));
  float *world = malloc(16 * n * sizeof(float));
  if (world == NULL) return 1;
  CHECK(croquis_edit_setup(s, ch, EDIT));

  CroquisSample samples[SAMPLES];
  CroquisPreviewInfo info = {0};
  for (int p = 0; p < previews; p++) {
    stroke(samples, p);
    CHECK(croquis_preview(s, samples, SAMPLES, &info));
  }
  if (info.first_frame != 200 || info.frames != 120) {
    fprintf(stderr, "preview solved %u frames from %d\n", info.frames, info.first_frame);
    return 1;
  }
  double sum = 0.0;
  for (int k = 0; k < poses; k++) {
    CHECK(croquis_pose_at(s, ch, (float)(k % 400), world, 16 * n));
    for (size_t j = 0; j < 16 * n; j++) sum += (double)world[j];
  }
  FILE *out = fopen(argv[2], "w");
  if (out == NULL) return 1;
  fprintf(out, "checksum %.17g\n", sum);
  if (write_frames(out, s, ch, world, n, "preview")) return 1;
  CHECK(croquis_commit(s, NULL));
  if (write_frames(out, s, ch, world, n, "commit")) return 1;

  /* Bad calls: each gets its code and a message, and changes nothing. */
  EXPECT(croquis_pose_at(NULL, ch, 0.0f, world, 16 * n), CROQUIS_NULL_ARGUMENT);
  EXPECT(croquis_pose_at(s, ch, 0.0f, world, 0), CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_pose_at(s, ch, 0.0f, world, 16 * n - 16), CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_pose_at(s, ch, 0.0f, (float *)((char *)world + 1), 16 * n - 16),
         CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_pose_at(s, ch + 7, 0.0f, world, 16 * n), CROQUIS_UNKNOWN_CHARACTER);
  EXPECT(croquis_pose_at(s, ch, NAN, world, 16 * n), CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_edit_setup(s, ch, "{\"controllers\": [\"NoSuchBone\"], \"first\": 200, \"last\": 319}"),
         CROQUIS_UNKNOWN_CONTROLLER);
  EXPECT(croquis_edit_setup(s, ch, "{not json"), CROQUIS_EDIT);
  EXPECT(croquis_edit_setup(s, ch, NULL), CROQUIS_NULL_ARGUMENT);
  CHECK(croquis_edit_setup(s, ch, EDIT));
  stroke(samples, 0);
  samples[3].x = NAN;
  EXPECT(croquis_preview(s, samples, SAMPLES, NULL), CROQUIS_EDIT);
  EXPECT(croquis_commit(s, NULL), CROQUIS_NOTHING_TO_COMMIT);
  EXPECT(croquis_preview(s, NULL, SAMPLES, NULL), CROQUIS_NULL_ARGUMENT);
  EXPECT(croquis_preview(s, samples, 0, NULL), CROQUIS_INVALID_ARGUMENT);
  uint32_t other = 0;
  EXPECT(croquis_load_path(s, "/nonexistent/clip.bvh", 0, &other), CROQUIS_IMPORT);
  EXPECT(croquis_load_memory(s, (const uint8_t *)"HIERARCHY", 9, CROQUIS_FORMAT_BVH, 0, &other),
         CROQUIS_IMPORT);
  EXPECT(croquis_load_memory(s, (const uint8_t *)"x", 1, 7, 0, &other), CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_load_path_up(s, argv[1], 0, 7, &other), CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_load_path_up(s, "/nonexistent/clip.bvh", 0, CROQUIS_UP_Z, &other), CROQUIS_IMPORT);
  CroquisSession *bad = NULL;
  EXPECT(croquis_session_new("warp-drive", &bad), CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_session_new(NULL, NULL), CROQUIS_NULL_ARGUMENT);

  /* The edit stack: undo takes the commit back, redo puts it again. */
  bool changed = false;
  CHECK(croquis_undo(s, ch, &changed));
  if (!changed) return 1;
  CHECK(croquis_redo(s, ch, &changed));
  if (!changed) return 1;
  if (write_frames(out, s, ch, world, n, "redo")) return 1;
  fprintf(out, "bad calls ok\n");

  /* Contacts: b (the same clip) holds ch's left hand with its right one. */
  uint32_t b = 0;
  CHECK(croquis_load_path(s, argv[1], 0, &b));
  char contacts[256];
  snprintf(contacts, sizeof contacts,
           "[{\"character\": %u, \"controller\": \"RightWrist\", \"to\": {\"character\": %u, "
           "\"controller\": \"LeftWrist\"}, \"frames\": [200, 260]}]",
           (unsigned)b, (unsigned)ch);
  CHECK(croquis_edit_setup(s, ch, EDIT));
  stroke(samples, previews / 2);
  CHECK(croquis_preview(s, samples, SAMPLES, NULL));
  uint32_t moved[2] = {0, 0};
  size_t moved_count = 0;
  float contact_error = -1.0f;
  EXPECT(croquis_commit_with_contacts(s, "[{\"character\": 0}]", moved, 2, &moved_count,
                                      &contact_error, 1),
         CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_commit_with_contacts(s, contacts, moved, 1, &moved_count, &contact_error, 1),
         CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_commit_with_contacts(s, contacts, moved, 2, &moved_count, &contact_error, 2),
         CROQUIS_INVALID_ARGUMENT);
  EXPECT(croquis_commit_with_contacts(s, NULL, moved, 2, &moved_count, &contact_error, 1),
         CROQUIS_NULL_ARGUMENT);
  CHECK(croquis_commit_with_contacts(s, contacts, moved, 2, &moved_count, &contact_error, 1));
  fprintf(out, "contacts moved %zu %u %u error %.9g\n", moved_count, (unsigned)moved[0],
          (unsigned)moved[1], (double)contact_error);
  if (write_frames(out, s, b, world, n, "held")) return 1;

  /* A line of action poses ch at frame 100; b's left hand holds ch's. */
  enum { LINE = 20 };
  float xy[2 * LINE];
  for (int i = 0; i < LINE; i++) {
    float t = (float)i / (float)(LINE - 1);
    xy[2 * i] = line_ends[0] + (line_ends[2] - line_ends[0]) * t + 30.0f;
    xy[2 * i + 1] = line_ends[1] + (line_ends[3] - line_ends[1]) * t;
  }
  char hands[256];
  snprintf(hands, sizeof hands,
           "[{\"character\": %u, \"controller\": \"LeftWrist\", \"to\": {\"character\": %u, "
           "\"controller\": \"LeftWrist\"}, \"frames\": [90, 110]}]",
           (unsigned)b, (unsigned)ch);
  EXPECT(croquis_pose_by_stroke(s, ch, 100.0f, NULL, xy, 1, NULL, &moved_count), CROQUIS_EDIT);
  EXPECT(croquis_pose_by_stroke(s, ch, 100.0f, NULL, NULL, LINE, NULL, &moved_count),
         CROQUIS_NULL_ARGUMENT);
  CHECK(croquis_pose_by_stroke(s, ch, 100.0f, NULL, xy, LINE, hands, &moved_count));
  fprintf(out, "posed %zu\n", moved_count);
  if (write_frame(out, s, ch, world, n, "pose", 100.0f)) return 1;
  if (write_frame(out, s, b, world, n, "pose", 100.0f)) return 1;
  fclose(out);

  croquis_session_free(s);
  croquis_session_free(NULL);
  free(world);
  return 0;
}
