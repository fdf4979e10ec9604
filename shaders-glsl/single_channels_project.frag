#version 450
#extension GL_GOOGLE_include_directive : require
#define CHANNELS
#define PROJECT
#include "single_body.glsl"
