#version 450
#extension GL_GOOGLE_include_directive : require
#define PREINTEGRATED
#define SHADED
#include "stack_body.glsl"
