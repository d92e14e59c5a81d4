/* vectors_app.inc - application suites (joint_ctrl, flight_ctrl), included
 * by vectors.c so they share its generator and line writer. Filled in as the
 * applications land. */
static void vec_run_apps(vec_t *v)
{
    (void)v;
}
