#include "common.hpp"

namespace freewrist {
namespace bindings {

void bind_estimation(py::module_&) {}

}  // namespace bindings
}  // namespace freewrist
