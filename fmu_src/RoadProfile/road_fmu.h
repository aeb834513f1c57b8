/* State of the road FMU: it has none that changes (the profile is a derived resource). */
#ifndef ROAD_FMU_H
#define ROAD_FMU_H

#include "road_core.h"

typedef struct {
    int unused;
} ModelState;

typedef struct {
    RoadProfile profile;  /* built at initialization from the parameters */
    int built;
} ModelResources;

#endif
