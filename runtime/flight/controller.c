/* The table of controllers ffm-flight can fly: adding one is a new controller_<name>.c and a line here. */
#include "controller.h"

#include <string.h>

static const flight_controller *const table[] = {
    &flight_controller_mlp,            /* the default: the first entry */
    &flight_controller_pd_ik,
    &flight_controller_resolved_rate,
    &flight_controller_hold_avoid,
    &flight_controller_plan,
    &flight_controller_mlp_hold,
    &flight_controller_mlp_rate,
};

int flight_controller_count(void)
{
    return (int)(sizeof table / sizeof table[0]);
}

const flight_controller *flight_controller_at(int i)
{
    return i >= 0 && i < flight_controller_count() ? table[i] : NULL;
}

const flight_controller *flight_controller_find(const char *name)
{
    int i;
    if (name == NULL) return NULL;
    for (i = 0; i < flight_controller_count(); i++)
        if (!strcmp(table[i]->name, name)) return table[i];
    return NULL;
}
