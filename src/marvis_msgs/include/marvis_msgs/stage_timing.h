// One stage's time on one frame, for marvis/timing (see StageTiming.msg).
#pragma once

#include <marvis_msgs/StageTiming.h>

#include <string>

namespace marvis_msgs {

inline StageTiming stageTiming(const std_msgs::Header& frame, const std::string& stage, const ros::Time& started,
                               double ms) {
  StageTiming t;
  t.header = frame;
  t.stage = stage;
  t.started = started;
  t.ms = float(ms);
  return t;
}

}  // namespace marvis_msgs
