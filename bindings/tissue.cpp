#include "common.hpp"

namespace freewrist {
namespace bindings {

void bind_tissue(py::module_&) {}

}  // namespace bindings
}  // namespace freewrist
