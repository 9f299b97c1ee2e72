/*
 * registry.c — the vehicle models terramc knows, by the name [vehicle] model takes.
 */
#include "terramc/vehicle.h"

#include <string.h>

static const tm_vehicle_ops *const MODELS[] = {
    &tm_tractor_ops,
    &tm_loader_ops,
    &tm_crawler_ops,
    &tm_ackermann_ops,
};

const tm_vehicle_ops *tm_vehicle_find(const char *name)
{
    for (size_t i = 0; name && i < sizeof MODELS / sizeof MODELS[0]; i++)
        if (!strcmp(name, MODELS[i]->name))
            return MODELS[i];
    return NULL;
}

const char *tm_vehicle_names(void)
{
    return "tractor, loader, crawler, ackermann";
}
