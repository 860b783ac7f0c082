/* Forward kinematics of a kinematic tree of hinge joints, frame by frame: the compiled kernel of
 * motionref.robot.kinematics.forward_kinematics (loaded with ctypes; no Python API used).
 *
 * Slots are the bodies in an order where every parent comes before its children (slot 0: the
 * root). Per frame f and slot s > 0 with parent p and joint angle a (the deployment stack's
 * RobotFK recursion, rest rotations as the MJCF writes them):
 *
 *     spin    = (cos(a/2), sin(a/2) * axis[s])        axis: normalize(rotate(rest[s], joint axis))
 *     quat[s] = quat[p] * (spin * rest[s])
 *     pos[s]  = pos[p] + rotate(quat[p], offset[s])
 *     rotate(q, v) = v (2w^2 - 1) + 2w (u x v) + 2u (u . v)     (q = (w, u), not normalized)
 *
 * The caller gives cos(a/2) and sin(a/2) of every joint angle (numpy computes them for a block
 * of frames with vector instructions, several times faster than one libm call per angle).
 * Quaternions are (w, x, y, z). Every array is C-contiguous float64; nothing is allocated. */

/* a * b, Hamilton product, (w, x, y, z) */
static void quat_mul(const double *a, const double *b, double *out)
{
    const double w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    const double x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    const double y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    const double z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    out[0] = w;
    out[1] = x;
    out[2] = y;
    out[3] = z;
}

/* out = base + rotate(q, v), rotate as the stack writes it (q used as given) */
static void add_rotated(const double *base, const double *q, const double *v, double *out)
{
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    const double scale = 2.0 * w * w - 1.0;
    const double dot2 = 2.0 * (x * v[0] + y * v[1] + z * v[2]);
    const double w2 = 2.0 * w;
    out[0] = base[0] + v[0] * scale + (y * v[2] - z * v[1]) * w2 + x * dot2;
    out[1] = base[1] + v[1] * scale + (z * v[0] - x * v[2]) * w2 + y * dot2;
    out[2] = base[2] + v[2] * scale + (x * v[1] - y * v[0]) * w2 + z * dot2;
}

/* World poses of the slots `out_slot` for `frames` frames.
 *   parent (slots,)           parent slot of each slot (slot 0: ignored)
 *   joint_column (slots,)     column of the half-angle arrays moving each slot (slot 0: ignored)
 *   rest (slots, 4), axis (slots, 3), offset (slots, 3): the tree, per slot
 *   root_pos (frames, 3), root_quat (frames, 4): the root pose
 *   cos_half, sin_half (frames, joint_stride): cos and sin of half of every joint angle
 *   out_slot (outputs,)       the slots to write, in output order
 *   work_pos (slots, 3), work_quat (slots, 4): scratch (one frame's tree, stays in L1)
 *   out_pos (frames, outputs, 3), out_quat (frames, outputs, 4): written */
void motionref_fk(long frames, long slots, const long *parent, const long *joint_column,
                  const double *rest, const double *axis, const double *offset,
                  const double *root_pos, const double *root_quat, const double *cos_half,
                  const double *sin_half, long joint_stride, long outputs, const long *out_slot,
                  double *work_pos, double *work_quat, double *out_pos, double *out_quat)
{
    double *pos = work_pos, *rot = work_quat;
    for (long f = 0; f < frames; f++) {
        const double *ch = cos_half + f * joint_stride;
        const double *sh = sin_half + f * joint_stride;
        for (int k = 0; k < 3; k++) pos[k] = root_pos[f * 3 + k];
        for (int k = 0; k < 4; k++) rot[k] = root_quat[f * 4 + k];
        for (long s = 1; s < slots; s++) {
            const long p = parent[s];
            const long j = joint_column[s];
            const double spin[4] = {ch[j], sh[j] * axis[s * 3 + 0], sh[j] * axis[s * 3 + 1], sh[j] * axis[s * 3 + 2]};
            double local[4];
            quat_mul(spin, rest + s * 4, local);
            add_rotated(pos + p * 3, rot + p * 4, offset + s * 3, pos + s * 3);
            quat_mul(rot + p * 4, local, rot + s * 4);
        }
        double *frame_pos = out_pos + f * outputs * 3;
        double *frame_quat = out_quat + f * outputs * 4;
        for (long o = 0; o < outputs; o++) {
            const long s = out_slot[o];
            for (int k = 0; k < 3; k++) frame_pos[o * 3 + k] = pos[s * 3 + k];
            for (int k = 0; k < 4; k++) frame_quat[o * 4 + k] = rot[s * 4 + k];
        }
    }
}

/* setuptools builds this file as an extension module; Python never imports it (ctypes loads it),
 * but Windows linkers want the module's init symbol to exist. */
void *PyInit__fk(void) { return 0; }
